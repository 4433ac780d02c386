"""Energy fields of the reactive planner (section III-B) and their forces F = −∇U, all in the table plane.

    U_g*(x)  = ½ k_g |x* − x|²       attraction to the planned state               (eq. 16)  k_g: attraction_gain [N/m]
    U_f(x)   = ½ k_d (x* − x)·ẋ      viscosity of the free-motion domain            (eq. 17)  k_d: viscous_gain [N·s/m]
    U_o,v    viscous field of an unknown object, critical damping D_W*             (eqs. 21–25)
    U_o,m    = θ·ψ                  operable object: its expected resistance          (eq. 18)
    U_o,r    = ½ k_0 |o* − x|²       inoperable object, centred on the Hausdorff point o* (eqs. 26–27)

The viscous field's force is the damping −k_d ẋ (the power it dissipates is k_d ẋ²). With both,
a tool far from g* cruises at v = k_g r_p / k_d: k_g and k_d set cruising speed and stiffness.

Unknown objects (eqs. 21–25, our reading): along n, the unit vector from the tool to the object's
centre, at a gap d between the tool's surface and the object's outline, the speed towards the
object may be at most

    v_lim(d) = min(v_cruise, √(v_safe² + 2 a max(0, d − d_creep)))

(a constant deceleration ``approach_deceleration`` a, then a creep over the last ``creep_gap``
d_creep, the outline's own uncertainty, at v_safe = 1 mm/s, the paper's V_safe at contact). The
paper's D_W* is the damping that makes v_lim the terminal speed under the drive f = F·n of the
other fields: D = f / v_lim ("critical": less lets the tool arrive faster, more stops it short).
At 100 Hz a damping D held for a tick T is stable only while D T / m ≪ 2 (m the tool's apparent
mass, ~3 kg), so D is capped at ``max_damping`` and, where the cap binds, the drive is cut to
D_max v_lim instead: the same terminal speed, and at contact a force of D_max v_safe (0.25 N)
rather than the drive's 8 N. The cut stops at ``touch_force`` (0.35 N): the skin flags a taxel as
touched above 0.1 N and a touch spreads over two or three, so a softer push would rest on the
object unseen (0.25 N did, for 3.6 s); the tool then arrives at touch_force / D_max (1.4 mm/s).
Lateral motion (across n) is not slowed: passing an object is free.

Inoperable objects (eqs. 26–27): the repulsion's centre o* is the Hausdorff point, the point of
O_i ∩ ε farthest from B = {x, g}: on the object's side away from both the tool and the target,
never on the line between them, so the field has no saddle there. Its force is a linear spring
that pushes the tool away from o*, active within ``clearance`` of the outline (it keeps the tool
off the object while g* leads it round): F = k_0 (clearance − gap) (x − o*) / |x − o*|. (The
paper's U = ½ k_0 |o* − x|² has its minimum at o*; the repulsive reading is the one that keeps the
robot away, as its text says.) Within the clearance the sum of the fields and the skin's measured
reaction is, besides, never turned into the object (``holding_off``, ``wall_bounds``): the viscous
fields' caps project the drive, and the projection must not trade the repulsion for a push into the
inoperable object beside an unknown one.
"""

from __future__ import annotations

import math

import numpy as np

from imp_ros.core.planning.belief import ObjectBelief

Push = tuple[np.ndarray, float]  # a push on an operable object: direction n (2,) unit, most along it [N]


def attractive_force(tool: np.ndarray, planned: np.ndarray, attraction_gain: float) -> np.ndarray:
    """−∇U_g* = k_g (x* − x) [N] for tool and planned positions [m]."""
    return attraction_gain * (planned - tool)


def viscous_force(tool_velocity: np.ndarray, viscous_gain: float) -> np.ndarray:
    """Force of the viscous field, −k_d ẋ [N], for the tool velocity [m/s]."""
    return -viscous_gain * tool_velocity


def cruise_speed(attraction_gain: float, viscous_gain: float, energy_radius: float) -> float:
    """Steady speed [m/s] far from the target, where |x* − x| = r_p: k_g r_p / k_d."""
    return attraction_gain * energy_radius / viscous_gain


def approach_speed_limit(gap: float | np.ndarray, cruise: float, safe_speed: float | np.ndarray, deceleration: float,
                         creep_gap: float) -> np.ndarray:
    """v_lim(d) [m/s] towards an unknown object at a gap d [m] (module docstring); elementwise over arrays
    of gaps and safe speeds."""
    room = np.maximum(0.0, np.subtract(gap, creep_gap))
    return np.minimum(cruise, np.sqrt(np.square(safe_speed) + 2.0 * deceleration * room))


def limit_towards(force: np.ndarray, tool_velocity: np.ndarray, directions: np.ndarray, speed_limits: np.ndarray,
                  viscous_gain: float, max_damping: float, touch_force: float,
                  external: np.ndarray | None = None, walls: np.ndarray | None = None,
                  push: Push | None = None, wall_touch_force: float | None = None) -> np.ndarray:
    """``force`` [N] (the drive of the other fields, before the free-space damping −k_d ẋ, which the
    caller adds once) with the viscous fields of the objects the tool is slowed towards (unknown ones,
    unexplained surface, operable ones not in contact) along ``directions`` n_i (unit, tool → object;
    (2,) or (m, 2)) and their ``speed_limits`` v_lim,i [m/s] (scalar or (m,)), all at once:

    - each n_i the drive pushes along, f_i = force·n_i > 0, is cut to c_i = min(f_i, C_i), the cap
      C_i = max(D_max v_lim,i, touch_force), and its damping raised from k_d to the critical
      D_i = max(k_d, c_i / v_lim,i) ≤ D_max (module docstring);
    - the cuts hold jointly: the drive is projected onto {F : F·n_i ≤ b_i for every i}
      (``project_onto_caps``), b_i = min(C_i, max(f_i, C_i − f_i)): the cap where the drive does not
      push along n_i (the others' cuts may turn the tool towards it up to C_i), f_i from C_i / 2 to
      C_i (the push is not cut, nor raised), and from C_i to C_i / 2 as f_i grows from 0, so that F*
      is continuous in the drive. With b_i = f_i for every f_i > 0, b_i fell from C_i to 0 as f_i
      crossed 0, and F* jumped by up to C_i: 11.4 N every third tick as an unknown object's f_i
      crossed 0 (random layout 46, whose fixed object was then first touched at 3.5 N). Cut one after
      another, a cut towards one object of a narrow gap pushed the tool towards the other
      (n₁·n₂ < 0), and the tool slid into the gap at 1 cm/s;
    - ``external`` [N] (2,), the force the environment is measured to exert on the tool (the skin's
      contact: an object being pushed pushes back), tightens the caps where it pushes towards n_i:
      b_i − max(0, F_ext·n_i) (F* then holds the tool back against it). A pushed spring's reaction
      drove the tool into the neighbour beside it at 1.7 cm/s, damped by D_max alone. Where it pushes
      away from n_i the cap is not loosened: the contact may end (slip) at any tick;
    - ``walls`` (k, 2), unit, tool → each inoperable object within the clearance: the drive is projected
      with F·w_j ≤ max(0, −F_ext·w_j) besides the caps (``holding_off``). Without them, the cap towards
      an unknown or operable neighbour took the repulsion's push off the fixed object away with the
      rest of the drive along n_i, and what was left, the attraction along the cap's edge, pressed the
      tool back into the fixed object it had probed: 1.3–2 N for a second, two more contacts, in a gap
      narrower than the tool between a fixed and an unknown object (random layouts 2 and 12).
    - ``push`` (n, P): the push on an operable object in contact, along n (unit), stays at most P [N],
      and its reaction presses the tool towards each neighbour opposite at most with its cap, towards
      each wall with ``wall_touch_force`` (``push_ceiling``; None: ``touch_force``: the planner raises the
      caps' touch force where the tool is wedged, not the walls').

    Across every n_i, unchanged: passing an object is free."""
    directions = np.asarray(directions, dtype=float).reshape(-1, 2)
    limits = np.asarray(speed_limits, dtype=float)
    if limits.ndim == 0:
        limits = np.full(len(directions), limits)
    external = np.zeros(2) if external is None else np.asarray(external, dtype=float)
    force = np.asarray(force, dtype=float)
    along = directions @ force
    caps = np.maximum(max_damping * limits, touch_force)
    active = along > 0.0  # driven towards it: slowed; moving off or past it: only its cap bounds the others' cuts
    cuts = np.minimum(along, caps)
    damping = np.where(active, np.minimum(np.maximum(viscous_gain, cuts / limits), max_damping), viscous_gain)
    bounds = np.minimum(caps, np.abs(along - caps / 2) + caps / 2)  # b_i: C_i − f_i, then f_i, capped at C_i
    bounds -= np.maximum(directions @ external, 0.0)
    walls = np.empty((0, 2)) if walls is None else np.asarray(walls, dtype=float).reshape(-1, 2)
    rows, most = push_ceiling(push, np.concatenate([directions, walls]),
                              np.concatenate([caps, np.full(len(walls), touch_force if wall_touch_force is None
                                                              else wall_touch_force)]))
    drive = project_onto_caps(force, np.concatenate([directions, walls, rows]),
                              np.concatenate([bounds, wall_bounds(walls, external), most]))
    return drive - ((damping - viscous_gain) * (directions @ tool_velocity)) @ directions


def guard_probe(force: np.ndarray, tool_velocity: np.ndarray, directions: np.ndarray, speed_limits: np.ndarray,
                max_damping: float, touch_force: float, external: np.ndarray | None = None) -> np.ndarray:
    """The probing force [N] (2,) with the viscous fields of the other objects near (``directions`` n_i
    (m, 2) unit, tool → object, ``speed_limits`` v_lim,i [m/s] (m,)): its push along each n_i capped
    at max(D_max v_lim,i, touch_force), less the push of ``external`` [N] (2,), the probed object's
    measured reaction, along n_i where it pushes towards it (``project_onto_caps``; as in
    ``limit_towards``), and a brake D_max (ẋ·n_i − v_lim,i) along each n_i the tool moves towards
    faster than v_lim,i. The probe pushes its object along its line; the object may give way, and
    the tool, following it, slid into an unknown neighbour at 3.4 cm/s, a first touch of 6.8 N
    (random layout 26). An elastic object pressed with 4 N, its contact turned as the tool slid round
    it, threw the tool at its neighbour at 4.5 cm/s, a first touch of 2.6 N (random layout 21)."""
    directions = np.asarray(directions, dtype=float).reshape(-1, 2)
    if not len(directions):
        return force
    limits = np.asarray(speed_limits, dtype=float)
    bounds = np.maximum(max_damping * limits, touch_force)
    if external is not None:
        bounds = bounds - np.maximum(directions @ np.asarray(external, dtype=float), 0.0)
    capped = project_onto_caps(np.asarray(force, dtype=float), directions, bounds)
    excess = np.maximum(directions @ tool_velocity - limits, 0.0)
    return capped - max_damping * (excess @ directions)


def wall_bounds(walls: np.ndarray, external: np.ndarray | None) -> np.ndarray:
    """The most F* may push towards each wall (``walls`` (k, 2) unit, tool → each inoperable object
    within the clearance), max(0, −F_ext·w_j) [N] (k,): what ``external`` [N] (2,), the measured
    reaction of the environment on the tool, pushes the tool away from it. So F* + F_ext never
    pushes into a wall, and F* may hold the tool against an object pressing it off one. With a
    bound of 0, a pushed elastic object that became blocking under the tool, its reaction pushing
    the tool towards an unknown neighbour 4 mm away, gave the reaction's tightened cap towards the
    neighbour (``limit_towards``) and the wall of the elastic one nearly opposite: their wedge's
    nearest point was far off, and F* threw the tool sideways at 30 N, into the neighbour at
    0.27 m/s (a first touch of 6.3 N; without the tightening, 35.6 N; random layout 6)."""
    walls = np.asarray(walls, dtype=float).reshape(-1, 2)
    if external is None:
        return np.zeros(len(walls))
    return np.maximum(-(walls @ np.asarray(external, dtype=float)), 0.0)


def push_ceiling(push: Push | None, directions: np.ndarray = np.empty((0, 2)),
                 caps: np.ndarray = np.empty(0)) -> tuple[np.ndarray, np.ndarray]:
    """The row (0 or 1, 2) and bound (0 or 1,) [N] that keep a push (n, P) along n at most P, and at
    most C_i / (−n·n_i) for each neighbour opposite the pushed object (``directions`` n_i (m, 2) unit,
    n·n_i < 0; ``caps`` C_i [N] (m,), ``limit_towards``'): the pushed object's reaction, −P n, must
    not press the tool towards it harder than its cap lets the drive. Held back only by the caps
    tightened by that reaction (``limit_towards``' ``external``), the tool pushed an elastic object
    with 12.6 N and slid 1 mm past an unknown neighbour at 2.5 cm/s, pressed towards it by 7.6 N,
    and touched it at 3.7 N (random layout 9); pressed by an elastic object's reaction into the
    fixed one it slid past 1.2 mm off at 6 cm/s, it touched that again at 7.3 N (random layout 12).
    The walls bound the push with ``touch_force`` (``limit_towards``' ``walls``, within the clearance:
    taken only within the creep gap, layouts 12 and 42 touched their fixed object twice)."""
    if push is None:
        return np.empty((0, 2)), np.empty(0)
    direction, most = np.asarray(push[0], dtype=float), float(push[1])
    opposite = -(np.asarray(directions, dtype=float).reshape(-1, 2) @ direction)
    facing = opposite > 0.0
    if facing.any():
        most = min(most, float((np.asarray(caps, dtype=float)[facing] / opposite[facing]).min()))
    return direction.reshape(1, 2), np.array([most])


def holding_off(force: np.ndarray, walls: np.ndarray, external: np.ndarray | None = None,
                push: Push | None = None, touch_force: float = 0.0) -> np.ndarray:
    """``force`` [N] (2,) projected onto {F : F·w_j ≤ b_j for every wall} (``walls`` (k, 2) unit, tool →
    each inoperable object within the clearance; b_j of ``wall_bounds``, 0 without ``external`` [N]):
    F* never presses a known inoperable object. Where the repulsion (eq. 27) outweighs the rest of
    the drive this is the drive itself; it cuts only what the caps of ``limit_towards`` or a push
    would otherwise turn into the object."""
    walls = np.asarray(walls, dtype=float).reshape(-1, 2)
    rows, most = push_ceiling(push, walls, np.full(len(walls), touch_force))
    return project_onto_caps(np.asarray(force, dtype=float), np.concatenate([walls, rows]),
                             np.concatenate([wall_bounds(walls, external), most]))


def project_onto_caps(force: np.ndarray, directions: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """The point (2,) nearest ``force`` of the polygon {F : F·n_i ≤ b_i} (directions n_i (m, 2) unit,
    bounds b_i (m,)): ``force`` itself if inside, else the nearest of its projections on the lines of
    the edges it breaks (F·n_i > b_i) that is inside (the projection on the polygon, when it lies on
    one edge), else the nearest vertex inside. Exact in the plane; m is a dozen at most. An empty
    polygon (caps that contradict each other) gives the vertex that breaks them least.

    Only the broken edges: the projection lies on an edge only if ``force`` is outside it (KKT). The
    projection on a line ``force`` is well inside of is a point inside the polygon too, far off,
    and it was taken whenever the true projection was a vertex: a drive of (7.7, −2.3) N just over
    two caps became (−9.3, 3.6) N, and the next tick's back again, ±16 N for 40 s with the tool
    shaking in place (random layout 4)."""
    along = directions @ force
    broken = along > bounds + _INSIDE
    if not broken.any():
        return force
    edges = force - (along - bounds)[broken, None] * directions[broken]
    inside = (edges @ directions.T <= bounds + _INSIDE).all(axis=1)
    if inside.any():
        edges = edges[inside]
        return edges[np.argmin(((edges - force) ** 2).sum(axis=1))]
    i, j = np.triu_indices(len(directions), k=1)
    determinant = directions[i, 0] * directions[j, 1] - directions[i, 1] * directions[j, 0]
    keep = np.abs(determinant) > 1e-9
    if not keep.any():
        return edges[np.argmin((along - bounds)[broken])]
    i, j, determinant = i[keep], j[keep], determinant[keep]
    vertices = np.column_stack([bounds[i] * directions[j, 1] - bounds[j] * directions[i, 1],
                                directions[i, 0] * bounds[j] - directions[j, 0] * bounds[i]]) / determinant[:, None]
    violation = (vertices @ directions.T - bounds).max(axis=1)
    inside = violation <= _INSIDE
    if not inside.any():
        return vertices[np.argmin(violation)]
    vertices = vertices[inside]
    return vertices[np.argmin(((vertices - force) ** 2).sum(axis=1))]


_INSIDE = 1e-9  # N, slack of the caps' test


OUTLINE_SAMPLES = 72  # points of an object's outline searched for o*, every 5°
_UNIT_CIRCLE = np.column_stack([np.cos(a := np.linspace(0.0, 2.0 * np.pi, OUTLINE_SAMPLES, endpoint=False)),
                                np.sin(a)])


def hausdorff_point(belief: ObjectBelief, tool: np.ndarray, goal: np.ndarray, energy_radius: float) -> np.ndarray | None:
    """o* [m] (eq. 27): of the object's outline points inside ε (the disc of radius r_p about the tool),
    sampled every 5°, the one farthest from the nearer of the tool and the goal; None when none
    lies in ε."""
    outline = belief.centre + belief.radius * _UNIT_CIRCLE
    to_tool = np.hypot(outline[:, 0] - tool[0], outline[:, 1] - tool[1])
    inside = to_tool <= energy_radius
    if not inside.any():
        return None
    points = outline[inside]
    distance = np.minimum(to_tool[inside], np.hypot(points[:, 0] - goal[0], points[:, 1] - goal[1]))
    return points[int(np.argmax(distance))]


def repulsive_force(tool: np.ndarray, centre: np.ndarray, gap: float, clearance: float, gain: float) -> np.ndarray:
    """k_0 (clearance − gap) (x − o*)/|x − o*| [N] within ``clearance`` [m] of the outline, else 0
    (``centre`` o* [m], ``gap`` the tool surface's distance to the outline [m])."""
    if gap >= clearance:
        return np.zeros(2)
    offset = tool - centre
    length = math.hypot(offset[0], offset[1])
    if length < 1e-9:
        return np.zeros(2)
    return gain * (clearance - gap) * offset / length


def pushing_force(belief: ObjectBelief, displacement: float, tool_velocity: np.ndarray, direction: np.ndarray,
                  max_force: float) -> np.ndarray:
    """The operable object's expected resistance along the push ``direction`` n (eq. 18, F = K̂ Δx + D̂ ẋ + Ĉ
    with Δx [m] the push since contact and ẋ the tool's speed along n), as a feed-forward [N] along n,
    between 0 and ``max_force`` [N]. Unknown terms count 0."""
    speed = max(0.0, float(tool_velocity @ direction))
    terms = (belief.stiffness * max(displacement, 0.0), belief.damping * speed, belief.constant_force)
    expected = sum(t for t in terms if math.isfinite(t))
    return min(max(expected, 0.0), max_force) * direction


def surface_gaps(tool: np.ndarray, centres: np.ndarray, radii: np.ndarray, tool_radius: float) -> np.ndarray:
    """Distance [m] (k,) between the tool's surface (a disc of ``tool_radius``) and each object's outline,
    the discs of centres [m] (k, 2) and radii [m] (k,)."""
    return np.hypot(centres[:, 0] - tool[0], centres[:, 1] - tool[1]) - radii - tool_radius


SECTORS = 12  # bearings round the tool, 30° each, an unexplained point's viscous field is taken once per


def nearest_per_sector(tool: np.ndarray, points: np.ndarray, tool_radius: float,
                       within: float) -> tuple[np.ndarray, np.ndarray]:
    """Of the points (k, 2) [m] whose gap to the tool's surface is below ``within`` [m], the nearest in
    each of ``SECTORS`` bearings round the tool: unit directions tool → point (m, 2) and gaps [m] (m,).
    One per sector: each viscous field raises the damping along its direction, and the points of one
    surface, seen by several taxels, must not add up."""
    offsets = np.asarray(points, dtype=float).reshape(-1, 2) - tool
    distance = np.hypot(offsets[:, 0], offsets[:, 1])
    gaps = distance - tool_radius
    near = (gaps < within) & (distance > 1e-9)
    if not near.any():
        return np.empty((0, 2)), np.empty(0)
    offsets, distance, gaps = offsets[near], distance[near], gaps[near]
    sector = np.floor((np.arctan2(offsets[:, 1], offsets[:, 0]) + np.pi) / (2.0 * np.pi) * SECTORS).astype(int) % SECTORS
    order = np.lexsort((gaps, sector))
    first = order[np.r_[True, np.diff(sector[order]) != 0]]
    return offsets[first] / distance[first, None], np.maximum(gaps[first], 0.0)
