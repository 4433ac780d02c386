"""The reactive planner (section III-C): one tick maps the tool's state, the objects and the skin's
contact to the motion intent, the planned state x* and F* or Δv.

Motion intent s = [s_a, s_p] (III-C, from the perception confidence of the object in contact):

- perceive (s_a): the skin touches an object whose model is not confident yet (class 'unknown'),
  the strongest contact's or another pressed beside it (``_to_probe``): probe it
  (``probing.probing_force``, x* = k*) until its class is known, or for at most
  ``ProbingParams.max_time`` (then it is taken as inoperable: an object that cannot be understood
  is not pushed; so is every object the skin's contact was assigned to during the probe, which
  is the same object under another id when the tracker merged or renamed its track), or until
  the contact has been lost for ``release_time``. The other objects near keep their viscous
  fields during the probe (``fields.guard_probe``): the probed object may give way, and the tool
  following it must meet its neighbours as gently as on the approach;
- approach (s_p): otherwise. An object's first class other than 'unknown' is the planner's decision
  and is not revisited (``decided``): the pairs of a push (the object sliding off the tool) fit no
  contact model and would throw its class back to unknown, and a second probe of it. x* = g*, the target mapped into ε round the inoperable objects
  (``local_target.free_local_target``, eqs. 29–30), nearest the target along the shortest way round
  every inoperable object known (``local_target.roadmap``, kept while they stay put), and

      F* = k_g (g* − x) − k_d ẋ                                  attraction, viscosity  (eqs. 16, 17, 34)
           with the unknown objects' viscous fields along n_i,    (``fields.limit_towards``, eqs. 21–25)
             all at once, last, and bounding the total with the contacts' measured reaction (held
             at its peak for ``reaction_hold``: ``_reaction``; the skin's contact is one per object
             pressed, ``belief.skin_contact``, and the planner's contact is the strongest); an
             operable object not in contact is met the same way at ``push_speed``, not at cruise
             (its class may be wrong: a fixed object taken for it was hit at 53 N); an unknown object
             the tool is within ``creep_gap`` of and the way to g* does not cross is passed, not
             pressed (a wall, as below): only the objects in the way are touched
           + the pushed operable object's expected resistance     (``fields.pushing_force``, eq. 18),
             before the unknown objects' viscous fields, so that a push never drives the tool into
             a neighbour faster than their approach allows,
             the push along n at most ``push_force`` in all and slowed above ``push_speed`` (when the
             object slips off the tool, what held it back is gone: no lunge), and never raised by
             the caps after it, nor so strong that its reaction presses the tool towards a
             neighbour opposite past that neighbour's cap (``fields.push_ceiling``). The feed-forward is
             K̂, D̂, Ĉ of a fit made so far, which a neighbour the object meets does not know: a push
             that has not advanced ``PUSH_PROGRESS`` for ``push_ramp_delay`` is raised by
             ``push_ramp_rate`` per second, up to ``push_force``, and falls back at that rate once it
             advances (``_push_ramp``; the tool held a movable object 1 cm short of the target at 2 N,
             K̂ Δx + Ĉ, against the 4.3 N of its friction and a neighbour's, and gave it up as stalled:
             random layout 45); an operable object
             that the skin feels pressed with ``push_force`` does not give way enough (an elastic
             one at K Δx = push_force) and is from then on treated as inoperable (``blocking``); so is
             one the tool has not advanced ``PUSH_PROGRESS`` into for ``push_stall_time``. A blocking
             elastic object still gives way sideways: it is gone round on its disc shrunk by
             ``squeeze_force`` / K̂ (``_squeezed``, half its radius at most), so the tool squeezes
             past it pressing it with about that force where a passage is narrower than the tool (a
             ring of two elastic and two fixed objects 3.2–3.7 cm apart round the target, the tool
             4 cm across: with their full discs the target was shut in, random layout 0)
           + each inoperable object's repulsion from its o*       (``fields.repulsive_force``, eqs. 26–27),
             before the viscous fields too (a repulsion must not push the tool into an unknown object);
             within ``clearance`` of it, the drive is projected with the viscous fields' caps so that
             it never presses it (``fields.holding_off``, ``limit_towards``'s walls); the clearance
             shrinks where the target or a passage the tool fits needs it (``_clearances``)

  bounded by ``max_force``. The unknown objects' caps press with at least ``touch_force``, raised while the
  tool is wedged (``_wedged_touch``: held still by the fields with a contact, an unknown object beside it
  pressed too lightly for the skin to see, so never probed). A contact with something no object of the
  list explains is slowed like an unknown object at zero gap: pressed with D_max v_safe, not the
  attraction's 8 N; so is the way towards the surface points the skin's proximity sees and no object
  explains (``belief.reading_surface``), the nearest in each 30° of bearing
  (``fields.nearest_per_sector``), at their gap.

    Δv  = F* T / m_a                                              eqs. 36–37 over the tick T, virtual mass m_a

An object the skin has seen rise above ``wrist_height`` (a point of the raised surface within
``RAISED_MARGIN`` of its disc: ``belief.reading_surface``) is, from then on, met by the wrist before
the probe: every field above takes its disc widened by ``wrist_radius`` − ``tool_radius`` (``_widened``;
the wrist's housings about the probe's axis). Taken at the probe's radius, a 20 cm fixed object
was first touched by the wrist at 9.5 N, the tool still 2 cm short of its creep (three_objects).

The targets of the scenario are visited in order: a target counts as reached when the tool enters
its target domain (distance ≤ tolerance); then the next one becomes active. After the last one the
planner keeps attracting the tool to it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from imp_ros.core.control.limits import clamp_norm
from imp_ros.core.planning.belief import Contact, ObjectBelief, on_discs
from imp_ros.core.planning.fields import (approach_speed_limit, attractive_force, cruise_speed, guard_probe,
                                          hausdorff_point, holding_off, limit_towards, nearest_per_sector,
                                          pushing_force, repulsive_force, surface_gaps, viscous_force)
from imp_ros.core.planning.local_target import Obstacles, Roadmap, discs_crossed, free_local_target, roadmap
from imp_ros.core.planning.probing import ProbingParams, probing_force
from imp_ros.core.world import in_target_domain

APPROACH, PERCEIVE = "approach", "perceive"
ROADMAP_TOLERANCE = 0.005  # m, an obstacle or goal moved by less keeps the roadmap
PUSH_PROGRESS = 0.005  # m along the push: a push that gains less than this in push_stall_time has stalled
GOAL_MARGIN = 1e-4  # m, the target lies this far outside an obstacle disc shrunk to hold it out
MIN_CLEARANCE = 0.005  # m, a passage between inoperable objects is open with this much on either side of the tool
MAX_SQUEEZE = 0.5  # share of its radius a blocking elastic object's disc is shrunk by at most (``_squeezed``)
WEDGE_DISTANCE = 0.002  # m, a tool that stays this near a point is held there (``_wedged_touch``)
RAISED_MARGIN = 0.01  # m, a raised surface point this far outside an object's disc is on it (``_note_raised``)


@dataclass(frozen=True)
class PlannerParams:
    """energy_radius r_p [m]; attraction_gain k_g [N/m]; viscous_gain k_d [N·s/m]; max_force [N];
    virtual_mass m_a [kg] for Δv; period T [s]; the contact fields' settings (SI units)."""

    energy_radius: float = 0.08
    attraction_gain: float = 100.0
    viscous_gain: float = 200.0
    max_force: float = 30.0
    virtual_mass: float = 4.0
    period: float = 0.01
    tool_radius: float = 0.02  # m, the probe's
    safe_speed: float = 0.001  # m/s, V_safe at contact with an unknown object
    approach_deceleration: float = 0.05  # m/s², a of v_lim
    creep_gap: float = 0.003  # m, the last stretch at V_safe: the outline's uncertainty
    max_damping: float = 250.0  # N·s/m, D_max (stability at 100 Hz)
    touch_force: float = 0.35  # N, the least push at the creep, so that the skin sees the touch
    clearance: float = 0.02  # m, kept between the tool and an inoperable object (its circle is known to ~1 cm)
    repulsion_gain: float = 300.0  # N/m, k_0
    push_force: float = 15.0  # N, most push on an operable object (attraction and feed-forward)
    push_speed: float = 0.02  # m/s, pushing faster than this is damped with D_max
    contact_force: float = 0.2  # N, least skin force that is a contact
    release_time: float = 0.5  # s, a probe ends when the contact has been lost this long
    probing: ProbingParams = field(default_factory=ProbingParams)
    push_stall_time: float = 3.0  # s, a push that gains less than PUSH_PROGRESS in this long is blocked
    push_ramp_delay: float = 1.0  # s, a push that gains less than PUSH_PROGRESS in this long is raised ...
    push_ramp_rate: float = 3.0  # N/s, ... by this much per second (``_push_ramp``)
    squeeze_force: float = 3.0  # N, a blocking elastic object is gone round pressed with about this much
    reaction_hold: float = 0.05  # s, the contact's measured reaction is held at its peak this long (``_reaction``)
    wrist_radius: float = 0.04  # m, the wrist's housings about the probe's axis (≥ tool_radius)
    wrist_height: float = 0.15  # m above the table, the flange (robot.yaml: tool_height + tool length)
    wedge_time: float = 1.0  # s, an approach that keeps the tool within WEDGE_DISTANCE this long with a contact ...
    wedge_rate: float = 0.3  # N/s, ... raises the unknown objects' touch_force by this much per second ...
    wedge_touch_force: float = 1.0  # N, ... up to this (``_wedged_touch``)


@dataclass(frozen=True)
class PlannerOutput:
    """One tick's result, all in the world plane: force [N], delta_v [m/s], planned state x* and g* [m],
    the intent and the object it concerns."""

    force: np.ndarray
    delta_v: np.ndarray
    planned_position: np.ndarray
    active_target: int
    reached_times: tuple[float, ...]
    local_target: np.ndarray | None = None
    intent: str = APPROACH
    object_id: int = -1  # the object it concerns: the probed one when perceiving, else the one in contact (−1: none)
    object_class: str = ""  # its label ('' : none)
    confidence: float = math.nan
    contact_force: float = 0.0  # N

    @property
    def done(self) -> bool:
        """Whether every target has been reached."""
        return self.active_target >= len(self.reached_times)


@dataclass
class _Probe:
    """A probe under way: the object, when and where it began, the push direction, the contact's objects."""

    object_id: int
    start_time: float
    start: np.ndarray
    direction: np.ndarray
    last_contact: float
    pressed: set[int] = field(default_factory=set)  # the objects the skin's contact was assigned to meanwhile


@dataclass
class _Push:
    """A contact with operable objects: where it began (for Δx), the object it is on now."""

    object_id: int
    start: np.ndarray
    progress_time: float = 0.0  # s, when the tool last advanced ``PUSH_PROGRESS`` along the push
    progress_point: np.ndarray | None = None  # m, the tool then
    raise_force: float = 0.0  # N, the push's raise (``ReactivePlanner._push_ramp``) ...
    raise_time: float = 0.0  # s, ... at this tick


@dataclass
class _Wedge:
    """The approach's hold on the tool (``ReactivePlanner._wedged_touch``): the tool's positions [m] at its ticks
    [s] of the last ``wedge_time`` (and the one before), the touch force's raise [N] at the last tick."""

    trail: deque[tuple[float, float, float]] = field(default_factory=deque)  # (time, x, y)
    raise_force: float = 0.0


def _mask(size: int, indices: np.ndarray) -> np.ndarray:
    """A boolean array of ``size``, true at ``indices``."""
    mask = np.zeros(size, dtype=bool)
    mask[indices] = True
    return mask


@dataclass(frozen=True)
class _Discs:
    """A tick's objects as arrays: centres [m] (k, 2), radii [m] (k,), whether each is unknown (k,)."""

    centres: np.ndarray
    radii: np.ndarray
    unknown: np.ndarray

    @staticmethod
    def of(objects: list[ObjectBelief]) -> _Discs:
        """The arrays of ``objects``."""
        return _Discs(np.array([o.centre for o in objects], dtype=float).reshape(-1, 2),
                      np.array([o.radius for o in objects], dtype=float),
                      np.array([o.unknown for o in objects], dtype=bool))


@dataclass(frozen=True)
class _Taken:
    """A tick's objects as the planner takes them (``ReactivePlanner._take``): the ones given and the
    planner's state they were taken in (``ReactivePlanner._taken_state``); decided and squeezed, then
    widened, by id and as discs."""

    given: tuple[ObjectBelief, ...]
    state: tuple
    squeezed: list[ObjectBelief]
    objects: list[ObjectBelief]
    by_id: dict[int, ObjectBelief]
    discs: _Discs


@dataclass(frozen=True)
class _Marked:
    """Which of ``taken``'s objects the planner goes round (``ReactivePlanner._marked``), in the state it
    decided that in: the marks (k,), the indices of the marked (read-only) and the mask (read-only)."""

    taken: _Taken
    state: tuple
    marks: tuple[bool, ...]
    inoperable: np.ndarray
    mask: np.ndarray


def towards(tool: np.ndarray, point: np.ndarray) -> np.ndarray:
    """The unit vector (2,) from the tool to ``point`` [m]."""
    offset = point - tool
    return offset / max(math.hypot(offset[0], offset[1]), 1e-9)


class ReactivePlanner:
    """Holds the target sequence, the probe under way and the objects it gave up on; ``tick`` plans."""

    def __init__(self, params: PlannerParams, targets: np.ndarray, tolerance: float) -> None:
        targets = np.asarray(targets, dtype=float).reshape(-1, 2)
        if len(targets) == 0:
            raise ValueError("the planner needs at least one target")
        self.params = params
        self.targets = targets
        self.tolerance = tolerance
        self.active_target = 0
        self.reached_times = [math.nan] * len(targets)
        self.not_understood: set[int] = set()  # probed for max_time without a class: treated as inoperable
        self.decided: dict[int, str] = {}  # object id → its first class other than unknown
        self.blocking: set[int] = set()  # operable objects pushed with push_force that did not give way
        self._probe: _Probe | None = None
        self._push: _Push | None = None
        self._wedge: _Wedge | None = None
        self._previous_target: np.ndarray | None = None
        self._ways: tuple[np.ndarray, Roadmap, Obstacles] | None = None  # ``_roadmap``'s key, roadmap, obstacles
        # ``_layout``'s key, answers, and the discs and marks it had them for
        self._layouts: tuple[np.ndarray, np.ndarray, Obstacles, _Discs, np.ndarray] | None = None
        self._taken: _Taken | None = None  # ``_take``'s last
        self._marked_last: _Marked | None = None  # ``_marked``'s last
        # (time [s], each object's id and its push −f_j n_j [N] (2,)) of the contact: ``_reaction``
        self._reactions: deque[tuple[float, tuple[tuple[int, np.ndarray], ...]]] = deque()
        self.raised: set[int] = set()  # objects seen rising above wrist_height: met by the wrist (``_widened``)
        self.seen: list[tuple[ObjectBelief, bool]] = []  # the last tick's objects as it took them, inoperable or not

    def _advance(self, tool: np.ndarray, time: float) -> None:
        while self.active_target < len(self.targets) and in_target_domain(
            tool, self.targets[self.active_target], self.tolerance
        ):
            self.reached_times[self.active_target] = time
            self.active_target += 1

    def tick(self, tool: np.ndarray, tool_velocity: np.ndarray, time: float,
             objects: list[ObjectBelief] = (), contact: Contact | None = None,
             unexplained: np.ndarray | None = None, raised: np.ndarray | None = None) -> PlannerOutput:
        """Plan from the tool position [m] and velocity [m/s] in the plane at ``time`` [s], the objects
        known now, the skin's contact (None: none), the surface points (k, 2) [m] it sees that no
        object explains and those it sees above ``wrist_height`` (None: none; ``belief.Surface``). The
        beliefs are not to be changed in place: what the planner derives from them is kept while the
        same ones come back (``_take``)."""
        self._advance(tool, time)
        p = self.params
        goal = self.targets[min(self.active_target, len(self.targets) - 1)]
        contact = contact if contact is not None and contact.total_force >= p.contact_force else None
        taken = self._take(objects, raised)
        objects, by_id, discs = taken.objects, taken.by_id, taken.discs
        touched = by_id.get(contact.object_id) if contact is not None else None
        probe = self._update_probe(tool, time, contact, touched, by_id)
        reaction = self._reaction(time, contact, by_id)
        gaps = surface_gaps(tool, discs.centres, discs.radii, p.tool_radius)
        marked = self._marked(taken)
        self.seen = list(zip(objects, marked.marks))
        inoperable = marked.inoperable
        clearances, obstacles = self._layout(goal, discs, inoperable)
        local = free_local_target(tool, goal, p.energy_radius, obstacles, self._previous_target,
                                  lambda: self._roadmap(goal, obstacles))
        self._previous_target = local
        if probe is not None:
            self._wedge = None  # the probe holds the tool itself
            force = probing_force(p.probing, probe.start, probe.direction, time - probe.start_time, tool, tool_velocity)
            force = force + self._held_push(contact, probe.object_id, by_id)
            planned = tool + float(force @ probe.direction) / p.attraction_gain * probe.direction
            probed = probe.pressed | {probe.object_id} | ({touched.id} if touched is not None else set())
            _, units, gaps_near, creep = self._slowed(tool, objects, discs, gaps, marked.mask, probed)
            force = guard_probe(force, tool_velocity, units, approach_speed_limit(
                gaps_near, cruise_speed(p.attraction_gain, p.viscous_gain, p.energy_radius), creep,
                p.approach_deceleration, p.creep_gap), p.max_damping, p.touch_force, reaction)
            intent = PERCEIVE
        else:
            pressing, pushed = self._pressing(contact, touched, by_id)
            force = self._approach_force(tool, tool_velocity, time, goal, local, objects, discs, gaps, clearances,
                                         marked.mask, pressing, pushed, reaction, unexplained)
            planned, intent = local, APPROACH
        force = clamp_norm(force, p.max_force)
        concerned = by_id.get(probe.object_id) if probe is not None else touched
        return PlannerOutput(
            force=force,
            delta_v=force * (p.period / p.virtual_mass),
            planned_position=planned,
            active_target=self.active_target,
            reached_times=tuple(self.reached_times),
            local_target=local,
            intent=intent,
            object_id=probe.object_id if probe is not None else -1 if contact is None else contact.object_id,
            object_class="" if concerned is None else concerned.label,
            confidence=math.nan if concerned is None else concerned.confidence,
            contact_force=0.0 if contact is None else contact.total_force,
        )

    def _wedged_touch(self, tool: np.ndarray, time: float, contact: Contact | None) -> float:
        """The least push [N] of the caps towards the unknown objects at ``time`` [s]: ``touch_force``, raised by
        ``wedge_rate`` per second while the tool is within ``WEDGE_DISTANCE`` of where it was ``wedge_time``
        before, all of it in the approach, with a contact, up to ``wedge_touch_force``, and lowered at that
        rate otherwise. The tool wedged between an object it pressed (blocking) and an unknown one 1–3 mm off:
        the cap towards the unknown one, less the pressed object's reaction (``fields.limit_towards``), pressed
        it with ~0.1 N, under ``contact_force``, so it was never probed, and the tool stayed within 2 mm for
        29 s (random layouts 72 and 52)."""
        p = self.params
        wedge = self._wedge = _Wedge() if self._wedge is None else self._wedge
        trail = wedge.trail
        step = time - trail[-1][0] if trail else 0.0
        trail.append((time, float(tool[0]), float(tool[1])))
        cutoff = time - p.wedge_time + 1e-9  # the tick times are multiples of the period, in floating point
        while len(trail) > 1 and trail[1][0] <= cutoff:
            trail.popleft()
        then, x, y = trail[0]
        if contact is not None and then <= cutoff and math.hypot(tool[0] - x, tool[1] - y) < WEDGE_DISTANCE:
            most = max(p.wedge_touch_force - p.touch_force, 0.0)
            wedge.raise_force = min(wedge.raise_force + p.wedge_rate * step, most)
        else:
            wedge.raise_force = max(wedge.raise_force - p.wedge_rate * step, 0.0)
        return p.touch_force + wedge.raise_force

    def _push_ramp(self, time: float) -> float:
        """The push's raise [N] at ``time`` [s] (the fit's feed-forward is short of what holds the object back
        now: module docstring): it grows by ``push_ramp_rate`` per second while the push has not advanced
        ``PUSH_PROGRESS`` for ``push_ramp_delay``, and falls at that rate otherwise, between 0 and
        ``push_force``: once the object gives way, F* comes back to the fit's push in a second or so,
        not in a tick (a spring would throw the tool back), nor is it kept (kept, it drove the tool after
        an object sliding off it sideways, away from the target: random layout 32). The caller's cut bounds
        it with the rest at push_force."""
        push, p = self._push, self.params
        step, push.raise_time = time - push.raise_time, time
        if time - push.progress_time > p.push_ramp_delay:
            push.raise_force = min(push.raise_force + p.push_ramp_rate * step, p.push_force)
        else:
            push.raise_force = max(push.raise_force - p.push_ramp_rate * step, 0.0)
        return push.raise_force

    def _reaction(self, time: float, contact: Contact | None, by_id: dict[int, ObjectBelief]) -> np.ndarray | None:
        """F_ext [N] (2,), the environment's measured push on the tool, as the caps and walls take it:
        −Σ f_j n_j over the contact with each object pressed (``belief.skin_contact``), the strongest
        of the last ``reaction_hold`` s while the contact lasts (None without one; a lost contact
        forgets it). The skin's force dips by up to 40 % for a frame as the contact
        moves between taxels; taken as it came, a dip loosened the cap towards an unknown neighbour
        for a tick, and F*, pushing an elastic object with 5 N, pressed the tool onto the fixed
        object beside it at 4.7 N (random layout 46). The same vector bounds the walls (a cap and a
        wall of two readings left an empty wedge: ``fields.wall_bounds``). The approach takes none from
        a contact on an object it does not push (fixed, or not understood): what that object pushes
        back with is the tool's own push, and a wall bound loosened by it let F* press a fixed object
        with what the skin read there, held at its peak: 29 N for 0.8 s, 48 N on it (random layout 28).
        The readings held are summed again each tick, without the objects not pushed now: held as
        summed, the push-back of an object a probe has just read fixed, from the probe's last ticks,
        loosened its wall for ``reaction_hold`` and the tool stayed on it (random layout 63)."""
        if contact is None:
            self._reactions.clear()
            return None
        if not self._reactions or self._reactions[-1][0] != time:
            self._reactions.append((time, tuple((c.object_id, -c.force * c.direction)
                                                for c in (contact, *contact.others))))
        while self._reactions[0][0] < time - self.params.reaction_hold - 1e-9:
            self._reactions.popleft()
        sums = [sum((push for i, push in reading if not self._unpushed(by_id.get(i))), np.zeros(2))
                for _, reading in self._reactions]
        return max(sums, key=lambda push: float(push @ push))

    def _roadmap(self, goal: np.ndarray, obstacles: Obstacles) -> Roadmap:
        """The ways to ``goal`` round every inoperable object known (``local_target.roadmap``), rebuilt
        only when the goal or an obstacle has moved, or grown, by ``ROADMAP_TOLERANCE`` or the obstacles
        are others (the object list changes at the understanding's 10 Hz and the tracker's circles
        jitter by a millimetre; g*'s own test of the straight lines always takes the obstacles of now)."""
        if self._ways is not None and self._ways[2] is obstacles:  # ``_layout`` kept them: the goal is the same too
            return self._ways[1]
        key = np.concatenate([[goal[0], goal[1], 0.0], obstacles.centres.ravel(), obstacles.radii])
        if (self._ways is None or self._ways[0].shape != key.shape
                or np.abs(self._ways[0] - key).max() > ROADMAP_TOLERANCE):
            self._ways = (key, roadmap(goal, obstacles), obstacles)
        else:  # kept: these obstacles are its own from now on
            self._ways = (*self._ways[:2], obstacles)
        return self._ways[1]

    def _taken_state(self) -> tuple:
        """What ``_take`` depends on besides the objects: the decisions, the blocking and the raised objects."""
        return tuple(self.decided.items()), frozenset(self.blocking), frozenset(self.raised)

    def _take(self, objects: list[ObjectBelief], raised: np.ndarray | None) -> _Taken:
        """The objects as the tick takes them: with their decided classes, squeezed, widened (``_with_decisions``,
        ``_squeezed``, ``_note_raised``, ``_widened``), by id and as discs; worked out again only when the
        objects (the same instances) or the state they were taken in are others: the object list changes
        at the understanding's 10 Hz, the planner ticks at 100."""
        taken, before = self._taken, self._taken_state()
        kept = (taken is not None and taken.state == before and len(taken.given) == len(objects)
                and all(a is b for a, b in zip(taken.given, objects)))
        squeezed = taken.squeezed if kept else self._squeezed(self._with_decisions(objects))
        if raised is not None:
            self._note_raised(squeezed, raised)
        state = before if kept and raised is None else self._taken_state()  # decisions or raised objects may be new
        if not kept or taken.state != state:
            widened = self._widened(squeezed)
            taken = self._taken = _Taken(tuple(objects), state, squeezed, widened, {o.id: o for o in widened},
                                         _Discs.of(widened))
        return taken

    def _marked(self, taken: _Taken) -> _Marked:
        """Which of the taken objects are inoperable (``_inoperable``), worked out again only when they or
        the objects not understood or blocking are others."""
        state = (frozenset(self.not_understood), frozenset(self.blocking))
        marked = self._marked_last
        if marked is None or marked.taken is not taken or marked.state != state:
            marks = tuple(self._inoperable(o) for o in taken.objects)
            inoperable = np.flatnonzero(marks)
            mask = _mask(len(marks), inoperable)
            inoperable.flags.writeable = mask.flags.writeable = False
            marked = self._marked_last = _Marked(taken, state, marks, inoperable, mask)
        return marked

    def _with_decisions(self, objects: list[ObjectBelief]) -> list[ObjectBelief]:
        """The objects with their decided classes (recording the new decisions)."""
        for o in objects:
            if not o.unknown:
                self.decided.setdefault(o.id, o.label)
        return [replace(o, label=self.decided[o.id]) if self.decided.get(o.id, o.label) != o.label else o
                for o in objects]

    def _slowed(self, tool: np.ndarray, objects: list[ObjectBelief], discs: _Discs, gaps: np.ndarray,
                inoperable: np.ndarray, exclude: set[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The objects within ε the tool is slowed towards, nearest first: the unknown and the operable
        ones (met at push_speed) but the ``inoperable`` (mask) and those with an id in ``exclude``. Their
        indices (m,), unit directions from the tool (m, 2), gaps [m] (m,) and creep speeds [m/s] (m,)."""
        p = self.params
        near = np.argsort(gaps, kind="stable")
        near = near[(gaps[near] < p.energy_radius) & ~inoperable[near]]
        if exclude:
            near = np.array([i for i in near if objects[i].id not in exclude], dtype=int)
        offsets = discs.centres[near] - tool
        units = offsets / np.maximum(np.hypot(offsets[:, 0], offsets[:, 1]), 1e-9)[:, None]
        creep = np.where(discs.unknown[near], p.safe_speed, p.push_speed)
        return near, units, gaps[near], creep

    def _note_raised(self, objects: list[ObjectBelief], raised: np.ndarray) -> None:
        """Record the objects seen rising above ``wrist_height``: a ``raised`` point (k, 2) [m] within
        ``RAISED_MARGIN`` of its disc."""
        seen = on_discs(raised, objects, RAISED_MARGIN).any(axis=0)
        self.raised.update(o.id for o, on in zip(objects, seen) if on)

    def _widened(self, objects: list[ObjectBelief]) -> list[ObjectBelief]:
        """The objects with the disc of each one seen rising above ``wrist_height`` (``_note_raised``, now or
        before) widened by wrist_radius − tool_radius (module docstring)."""
        extra = self.params.wrist_radius - self.params.tool_radius
        return [replace(o, radius=o.radius + extra) if o.id in self.raised else o for o in objects]

    def _squeezed(self, objects: list[ObjectBelief]) -> list[ObjectBelief]:
        """The objects with each blocking elastic one's disc shrunk by what it gives way under
        ``squeeze_force``: squeeze_force / K̂ (K̂ estimated, > 0), ``MAX_SQUEEZE`` of its radius at most."""
        force = self.params.squeeze_force
        return [replace(o, radius=o.radius - min(force / o.stiffness, MAX_SQUEEZE * o.radius))
                if o.id in self.blocking and o.label == "elastic" and o.stiffness > 0.0 else o for o in objects]

    def _pressing(self, contact: Contact | None, touched: ObjectBelief | None,
                  by_id: dict[int, ObjectBelief]) -> tuple[Contact | None, ObjectBelief | None]:
        """The contact the approach acts on, and its object: the skin's strongest, or, when that is on an
        object not pushed (``_unpushed``), the strongest of its others with ``contact_force`` or more on an
        operable object not blocking, with the rest as its others. Pushing a movable object with a fixed one
        behind the tool, the skin's strongest went to the fixed one and back tick by tick, and with it the
        push: off, the movable one was met as an operable object not in contact, F* jumped by 9 N, and the
        tool touched the fixed one again (random layout 63)."""
        if contact is None or not self._unpushed(touched):
            return contact, touched
        first = self._strongest_other(contact, by_id, lambda b: b.operable and b.id not in self.blocking)
        if first is None:
            return contact, touched
        rest = (replace(contact, others=()), *(c for c in contact.others if c is not first))
        return replace(first, others=rest), by_id[first.object_id]

    def _strongest_other(self, contact: Contact, by_id: dict[int, ObjectBelief],
                         wanted: Callable[[ObjectBelief], bool]) -> Contact | None:
        """The strongest of ``contact``'s others pressed with ``contact_force`` or more on an object of the list
        that is ``wanted`` (the first of equals), or None."""
        for other in sorted(contact.others, key=lambda c: -c.force):
            belief = by_id.get(other.object_id)
            if other.force >= self.params.contact_force and belief is not None and wanted(belief):
                return other
        return None

    def _unpushed(self, belief: ObjectBelief | None) -> bool:
        """Whether the planner never pushes ``belief`` (fixed, or not understood); False for None."""
        return belief is not None and (belief.inoperable or belief.id in self.not_understood)

    def _inoperable(self, belief: ObjectBelief) -> bool:
        """Whether the planner goes round ``belief``: never pushed, or its push blocked (``blocking``)."""
        return self._unpushed(belief) or belief.id in self.blocking

    def _update_probe(self, tool: np.ndarray, time: float, contact: Contact | None, touched: ObjectBelief | None,
                      by_id: dict[int, ObjectBelief]) -> _Probe | None:
        """The probe under way after this tick's contact (started, continued or ended), or None."""
        probe, p = self._probe, self.params
        if probe is not None:
            belief = by_id.get(probe.object_id)
            if contact is not None:  # pressed: a probed object moves, and its outline in the list lags
                probe.last_contact = time
                pressed = by_id.get(contact.object_id)
                # the probed object under another id: its track gone (merged), or a new unknown one; not
                # an understood neighbour the skin presses harder beside it, whose class stands
                if contact.object_id >= 0 and (belief is None or pressed is None or pressed.unknown):
                    probe.pressed.add(contact.object_id)
            if belief is not None and not belief.unknown:
                probe = None  # understood
            elif time - probe.start_time > p.probing.max_time:
                # what the tool pressed all along is not understood, under whichever id the list has it now:
                # a track merged into an operable neighbour's took its class, and the planner pushed
                # the fixed object it had probed for 8 s, then met it at the push speed (21 N, layout 15)
                self.not_understood |= {probe.object_id} | probe.pressed
                probe = None
            elif time - probe.last_contact > p.release_time:
                probe = None  # lost: the approach brings the tool back to it
        if probe is None and (unknown := self._to_probe(contact, touched, by_id)) is not None:
            probe = _Probe(unknown.id, time, tool.copy(), towards(tool, unknown.centre), time)
        self._probe = probe
        return probe

    def _held_push(self, contact: Contact | None, probed: int, by_id: dict[int, ObjectBelief]) -> np.ndarray:
        """Σ f_j n_j [N] (2,) over the contacts on the understood operable objects apart from the ``probed``
        one: what the tool presses them with now, kept during a probe of another object so that they
        do not push it about. Probing an unknown object beside an elastic one pressed at 7 N, the spring
        threw the tool at 4.8 cm/s and the probed object's touch rose to 1.7 N (random layout 77). An
        object whose disc overlaps the probed one's is that object under another id of the tracker's
        (a movable one probed as a new track and held as its old one was pushed on: three_objects), and
        nothing is held while the probed object is not in the list."""
        held = np.zeros(2)
        target = by_id.get(probed)
        if contact is None or target is None:
            return held
        for c in (contact, *contact.others):
            belief = by_id.get(c.object_id)
            if (belief is None or belief.id == probed or belief.unknown or self._unpushed(belief)
                    or np.hypot(*(belief.centre - target.centre)) < belief.radius + target.radius):
                continue
            held += c.force * c.direction
        return held

    def _to_probe(self, contact: Contact | None, touched: ObjectBelief | None,
                  by_id: dict[int, ObjectBelief]) -> ObjectBelief | None:
        """The object in contact to probe: the strongest contact's if it is unknown, else the strongest
        of the others pressed with at least ``contact_force`` that is (None: none). s_a comes from the
        confidence of every object in contact (III-C): pushing an elastic object at 7 N, the tool pressed
        an unknown movable neighbour at 1 N for 0.8 s, never probed it, and reached the target with it
        read unknown (random layout 77)."""
        if contact is None:
            return None

        def unknown(belief: ObjectBelief) -> bool:
            return belief.unknown and belief.id not in self.not_understood

        if touched is not None and unknown(touched):
            return touched
        other = self._strongest_other(contact, by_id, unknown)
        return None if other is None else by_id[other.object_id]

    def _layout(self, goal: np.ndarray, discs: _Discs, inoperable: np.ndarray) -> tuple[np.ndarray, Obstacles]:
        """The clearances [m] (k,) kept from the objects (``_clearances``, read-only) and the obstacle discs of
        the inoperable ones (``inoperable``: their indices), worked out again only when the goal or the
        objects are others: the object list changes at the understanding's 10 Hz, the planner ticks at 100.
        The same discs and marks as ``_take`` and ``_marked`` kept them (the same instances) and the same goal
        are the same layout without building its key."""
        kept = self._layouts
        if kept is not None and kept[3] is discs and kept[4] is inoperable and kept[0][2] == goal[0] \
                and kept[0][3] == goal[1]:
            return kept[1], kept[2]
        key = np.concatenate([[len(discs.radii), len(inoperable)], goal, discs.centres.ravel(), discs.radii, inoperable])
        if kept is None or kept[0].shape != key.shape or not (kept[0] == key).all():
            clearances = self._clearances(goal, discs, inoperable)
            clearances.flags.writeable = False
            reach = discs.radii[inoperable] + self.params.tool_radius + clearances[inoperable]
            kept = (key, clearances, Obstacles(discs.centres[inoperable], reach))
        self._layouts = (*kept[:3], discs, inoperable)
        return self._layouts[1], self._layouts[2]

    def _clearances(self, goal: np.ndarray, discs: _Discs, inoperable: np.ndarray) -> np.ndarray:
        """The clearance [m] (k,) kept from each object (the obstacle discs of g* and the roadmap, the
        repulsion's and the walls' reach; ``inoperable``: the indices of the inoperable objects):
        ``clearance``, the margin for the outline's uncertainty, where the layout leaves room for it;
        less where it does not:

        - where the tool at the target is nearer the object's outline (``GOAL_MARGIN`` inside that): a
          target 1–2 cm from an object lay inside its obstacle disc, g* could never reach it and the
          repulsion held the tool ~2 cm short (random layout 0: 30 s shuttling 6 mm from it);
        - half what the tool leaves free in a passage between two inoperable objects that it fits
          with ``MIN_CLEARANCE`` on either side (less ``GOAL_MARGIN``, so that the discs do not meet):
          with the full clearance a 6.5–7 cm passage (tool 4 cm) was shut, the target behind a ring of
          objects seemed shut in, and the tool went round and round it (random layouts 0 and 17).
          Passages narrower than that stay shut."""
        p = self.params
        out = np.minimum(np.maximum(surface_gaps(goal, discs.centres, discs.radii, p.tool_radius) - GOAL_MARGIN, 0.0),
                         p.clearance)
        if len(inoperable) > 1:
            centres, radii = discs.centres[inoperable], discs.radii[inoperable]
            free = (np.hypot(centres[:, None, 0] - centres[None, :, 0], centres[:, None, 1] - centres[None, :, 1])
                    - radii[:, None] - radii[None, :] - 2.0 * p.tool_radius) / 2.0  # either side of the tool
            np.fill_diagonal(free, np.inf)
            free = np.where(free >= MIN_CLEARANCE, free - GOAL_MARGIN, np.inf).min(axis=1)
            out[inoperable] = np.minimum(out[inoperable], free)
        return out

    def _approach_force(self, tool: np.ndarray, tool_velocity: np.ndarray, time: float, goal: np.ndarray,
                        local: np.ndarray, objects: list[ObjectBelief], discs: _Discs, gaps: np.ndarray,
                        clearances: np.ndarray, inoperable: np.ndarray, contact: Contact | None,
                        touched: ObjectBelief | None, reaction: np.ndarray | None,
                        unexplained: np.ndarray | None) -> np.ndarray:
        """F* of the intent s_p (module docstring) at ``time`` [s]; ``gaps`` [m] from the tool's surface to
        each object, ``clearances`` [m] kept from each (``_clearances``), ``inoperable`` whether each is
        (the touched object may become so here: ``blocking``)."""
        p = self.params
        cruise = cruise_speed(p.attraction_gain, p.viscous_gain, p.energy_radius)
        touch = self._wedged_touch(tool, time, contact)
        drive = attractive_force(tool, local, p.attraction_gain)
        push = None  # (n, the push along it) of a push under way (``fields.push_ceiling``)
        if touched is not None and touched.operable and contact.force >= p.push_force:
            self.blocking.add(touched.id)
        if touched is not None and touched.operable and touched.id not in self.blocking:
            if self._push is None:
                self._push = _Push(touched.id, contact.point.copy(), time, tool.copy(), raise_time=time)
            # the contact goes on: the same push, Δx from where it began, under whichever id the list has
            # the object now (restarted on a renamed track, Δx fell to 0 with the feed-forward K̂ Δx, and
            # the tool held an elastic object at the attraction's 8 N for 53 s, never reaching push_force:
            # neither through nor gone round, random layout 5)
            self._push.object_id = touched.id
            n = contact.direction
            if float((tool - self._push.progress_point) @ n) >= PUSH_PROGRESS:
                self._push.progress_time, self._push.progress_point = time, tool.copy()
            elif time - self._push.progress_time > p.push_stall_time:
                # pushed without giving way: an elastic object held at K Δx below push_force (the
                # attraction's 8 N with its K̂ unknown on a renamed track: 53 s in random layout 5)
                self.blocking.add(touched.id)
            displacement = float((contact.point - self._push.start) @ n)
            drive = drive + pushing_force(touched, displacement, tool_velocity, n, p.push_force) \
                + self._push_ramp(time) * n
            along, speed = float(drive @ n), float(tool_velocity @ n)
            cut = min(along, p.push_force) - p.max_damping * max(0.0, speed - p.push_speed)
            drive = drive + (cut - along) * n
            push = (n, cut)
        elif contact is None or touched is not None:  # lost, or on an object not pushed: the push is over
            self._push = None  # (a contact no object explains, the track dropped for a tick, keeps it)
        # the objects within ε, nearest first: the viscous fields of the unknown ones and of the operable ones
        # not pushed now (met at push_speed), applied jointly (fields.limit_towards); the repulsion of the
        # inoperable ones within their clearance, which are walls too, never pressed (fields.holding_off)
        pushed = {touched.id} if touched is not None and touched.operable else set()
        if pushed & self.blocking:
            inoperable = inoperable | np.array([o.id in pushed for o in objects], dtype=bool)
        slowed, units, gaps_near, creep = self._slowed(tool, objects, discs, gaps, inoperable, pushed)
        directions = [units]  # (m, 2) arrays, and their speed limits (m,), joined for limit_towards
        limits = [approach_speed_limit(gaps_near, cruise, creep, p.approach_deceleration, p.creep_gap)]
        near = np.argsort(gaps, kind="stable")
        # within the creep gap an inoperable object is a wall even where its clearance is 0 (the target
        # inside it: a pushed object stuck on the target was pressed at 2 N for 100 s, random layout 21)
        held_off = near[(gaps[near] < p.energy_radius) & inoperable[near]
                        & (gaps[near] < np.maximum(clearances[near], p.creep_gap))]
        for index in held_off:  # the repulsion is zero beyond the clearance
            centre = hausdorff_point(objects[index], tool, goal, p.energy_radius)
            if centre is not None:
                drive = drive + repulsive_force(tool, centre, float(gaps[index]), float(clearances[index]),
                                                p.repulsion_gain)
        walls = np.array([towards(tool, objects[i].centre) for i in held_off]).reshape(-1, 2)
        # an unknown object within the creep gap that the way to g* does not go through is passed, not
        # pressed: a wall too (the touch force pressed the tool onto one it was passing at 3 cm/s, a
        # 10 ms graze too short to classify it, random layout 33)
        creeping = discs.unknown[slowed] & (gaps_near < p.creep_gap)
        if creeping.any():
            passed = slowed[creeping]
            crossed = discs_crossed(tool, local, discs.centres[passed], discs.radii[passed] + p.tool_radius)
            walls = np.vstack([walls, units[creeping][~crossed]])
        known = {o.id for o in objects}  # a contact with something the object list does not explain:
        unexplained_contacts = [c.direction for c in ((contact, *contact.others) if contact is not None else ())
                                if c.object_id not in known]
        if unexplained_contacts:
            directions.append(np.array(unexplained_contacts))
            limits.append(np.full(len(unexplained_contacts), p.safe_speed))
        if unexplained is not None and len(unexplained):
            sectors, sector_gaps = nearest_per_sector(tool, unexplained, p.tool_radius, p.energy_radius)
            directions.append(sectors)
            limits.append(approach_speed_limit(sector_gaps, cruise, p.safe_speed, p.approach_deceleration, p.creep_gap))
        directions = np.concatenate(directions)
        if len(directions):
            drive = limit_towards(drive, tool_velocity, directions, np.concatenate(limits), p.viscous_gain,
                                  p.max_damping, touch, reaction, walls, push, p.touch_force)
        elif len(walls):
            drive = holding_off(drive, walls, reaction, push, p.touch_force)
        return drive + viscous_force(tool_velocity, p.viscous_gain)
