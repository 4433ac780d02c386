"""Seeded random clutter layouts, and whether a layout can be solved with or without pushing.

Paper, sections V-B/V-C: the simulated trials are "randomly generated scenarios" on a 1.2 × 0.9 m
table of upright cylinders (10 cm diameter, friction 0.5), each fixed or movable; their difficulty
grows with the number of objects n₁ (1, 3 or 6), the share of fixed objects n₂ and the number of
targets n₃; before the stress tests the paper "identified the feasibility of the generated trials"
(its upper bound R_δ). Section VI calls a layout where "collision-free trajectories were
unavailable" one with an "unsolvable free-motion space", solved by interacting with the operable
objects (ours: movable, elastic) and going round the inoperable ones (ours: fixed). Our terms:

    C_free(S)        the tool's free space of ``imp_ros.evaluation.free_space`` with the objects S as
                     obstacles (table shrunk by the tool radius r_t, reach annulus, discs r_i + r_t),
                     the component that holds the home tool position p₀, on its grid
    collision_free   every target lies in C_free(all objects): a path exists without touching anything
                     (the paper's "collision-free trajectory")
    solvable         every target lies in C_free(fixed objects only): a path exists once the movable
                     and elastic objects are pushed out of the way (the paper's feasibility, R_δ)

A target lies in C_free when a cell of the component has its centre within r_g + half the cell
diagonal of it (r_g the scenario's ``target_tolerance``): the cell could hold a tool position
inside the target domain 𝒢 (eq. 1). The order of the targets does not matter: all of them in
the one component of p₀ means a path joins each to the next. ``solvable`` is an upper bound: it
ignores how far an elastic object yields (|F| / K, at most 30 N / K with the controller's clamp),
where a pushed object ends up, and the arm above the tool.

``random_scenario(seed, objects)`` draws with ``numpy.random.default_rng(seed)`` only, so a seed
gives the same scenario on every machine with the pinned numpy (numpy may change a Generator's
streams between releases). The ranges (every draw uniform in its range unless said otherwise):

    targets          1 or 2, equally likely, each at 0.32–0.72 m from the base axis with a bearing
                     within ±70° of +x and |y| ≤ 0.32 m, ≥ 0.15 m from p₀, ≥ 0.12 m from the other
    objects          ``objects`` if given (1–6), else 1–6 equally likely (the paper's n₁: 1, 3, 6)
    kind             fixed, movable or elastic, equally likely (n₂ from 0 to 100 % over the seeds)
    radius           0.035–0.06 m (the paper: 0.05 m);  height 0.10 m for all (below the wrist)
    fixed            friction 0.5 (the paper's)
    movable          mass 0.3–0.6 kg, friction 0.3–0.5
    elastic          K 200–600 N/m, D 4–12 N·s/m, mass 0.3–0.6 kg, friction 0.05–0.2

Placement. The path is the polyline p₀ → target 1 (→ target 2); a leg is one of its segments.

    pocket layout    with probability 0.35 when there are 3 or more objects: all of them on a ring
                     round the last target (the paper's cabinet: the goal among clutter), the first
                     facing the way in, neighbours 5–30 mm apart surface to surface (less than the
                     tool's 40 mm, so the ring is closed) unless the least distance to the target
                     below spreads them; bearings ± 2°
    open layout      each object, with probability 0.45 (from the second on) in a wall: beside a
                     placed object, 5–30 mm from it, across the leg nearest to it (± 30°); with 0.4
                     on the path: a fraction 0.15–0.85 along a leg, sideways N(0, 0.04 m) clipped
                     to ± 0.08 m; else (0.15) anywhere in the targets' region
    clearances       a draw is repeated (a ring place 50 times, then as in an open layout) until
                     the disc is on the table, outside the reach's inner radius + 5 mm (the arm's
                     base and lower links stand there: objects at 9 cm from the base axis were
                     swept through at 1.7 kN), ≥ 5 mm from every other object, ≥ r_t + 5 mm from
                     the tool at p₀, and ≥ r_t + r_g + 5 mm from every target

All lengths in m, in the world frame (origin on the
base axis, x forward, z up); the robot's home, tool radius and reach come from ``RobotConfig``
(``config/robot.yaml`` by default). The result is validated by ``parse_scenario``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from imp_ros.core.robot_config import RobotConfig, load_robot_config
from imp_ros.core.scenario import OBJECT_KINDS, Scenario, parse_scenario
from imp_ros.evaluation.free_space import DEFAULT_RESOLUTION, free_space_grid

MAX_OBJECTS = 6
OBJECT_HEIGHT = 0.10  # m, every generated object: lower than the wrist (0.15 m above the table)
RADIUS_RANGE = (0.035, 0.06)  # m
MASS_RANGE = (0.3, 0.6)  # kg, movable and elastic
MOVABLE_FRICTION_RANGE = (0.3, 0.5)
ELASTIC_FRICTION_RANGE = (0.05, 0.2)
FIXED_FRICTION = 0.5
STIFFNESS_RANGE = (200.0, 600.0)  # N/m, K
DAMPING_RANGE = (4.0, 12.0)  # N·s/m, D
TARGET_RADIUS_RANGE = (0.32, 0.72)  # m, distance of a target from the base axis
TARGET_MAX_ABS_Y = 0.32  # m
TARGET_MIN_FROM_HOME = 0.15  # m
TARGET_MIN_APART = 0.12  # m
BEARING_LIMIT = math.radians(70.0)  # rad, of a target (or a free object) about the base axis, from +x
POCKET_PROBABILITY = 0.35  # a layout of 3 or more objects is a pocket: all of them in a ring round the last target
POCKET_MIN_OBJECTS = 3
RING_JITTER = math.radians(2.0)  # rad, off the ring's bearings
RING_ATTEMPTS = 50  # ring places tried for an object before it is placed as in an open layout
WALL_PROBABILITY = 0.45  # open layout: an object beside a placed one, across the path
WALL_GAP_RANGE = (0.005, 0.03)  # m, surface to surface: narrower than the tool (0.04 m) but for the clearance
WALL_TURN_LIMIT = math.radians(30.0)  # rad, off the across-the-path direction
PATH_PROBABILITY = 0.4  # on the path (also for a wall with nothing placed yet); the rest (0.15): anywhere
PATH_FRACTION_RANGE = (0.15, 0.85)
SIDEWAYS_SIGMA = 0.04  # m
SIDEWAYS_LIMIT = 0.08  # m
CLEARANCE = 0.005  # m, kept between a generated object and anything else
TARGET_TOLERANCE = 0.005  # m, r_g
TIME_LIMIT = 120.0  # s
_ATTEMPTS = 2000


class GenerationError(ValueError):
    """A layout that cannot be drawn: the message names the argument or the object that failed."""


@dataclass(frozen=True)
class ScenarioProperties:
    """What a scenario is, for tests and campaign tables.

    kinds: object count per kind; fixed_ratio: share of fixed objects (the paper's n₂; 0 when there
    are none); min_object_gap: smallest surface-to-surface distance [m] between two objects (inf:
    fewer than two); start_clearance: smallest distance [m] between the tool's disc at home and an
    object (inf: none); path_distances: per object, the distance [m] from its centre to the
    polyline p₀ → target 1 → … (the straight path); free_area / free_area_fixed: area [m²] of
    C_free(all objects) and C_free(fixed objects).
    """

    objects: int
    targets: int
    kinds: dict[str, int]
    fixed_ratio: float
    min_object_gap: float
    start_clearance: float
    path_distances: dict[str, float]
    collision_free: bool
    solvable: bool
    free_area: float
    free_area_fixed: float


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _draw_targets(rng: np.random.Generator, robot: RobotConfig) -> list[tuple[float, float]]:
    """1 or 2 targets [m], in the working region (see the module docstring)."""
    count = int(rng.integers(1, 3))
    home = np.asarray(robot.home_xy, dtype=float)
    targets: list[tuple[float, float]] = []
    for _ in range(_ATTEMPTS):
        point = np.round(_polar(rng), 4)
        if abs(point[1]) > TARGET_MAX_ABS_Y or np.linalg.norm(point - home) < TARGET_MIN_FROM_HOME:
            continue
        if any(math.dist(point, t) < TARGET_MIN_APART for t in targets):
            continue
        targets.append((float(point[0]), float(point[1])))
        if len(targets) == count:
            return targets
    raise GenerationError(f"no {count} targets found in {_ATTEMPTS} draws")  # pragma: no cover


def _draw_object(rng: np.random.Generator, name: str) -> dict[str, Any]:
    """Kind and parameters of one cylinder (position set by the caller)."""
    kind = OBJECT_KINDS[int(rng.integers(0, len(OBJECT_KINDS)))]
    spec: dict[str, Any] = {"name": name, "kind": kind, "radius": round(_uniform(rng, RADIUS_RANGE), 4),
                            "height": OBJECT_HEIGHT}
    if kind == "fixed":
        spec["friction"] = FIXED_FRICTION
        return spec
    spec["mass"] = round(_uniform(rng, MASS_RANGE), 3)
    if kind == "movable":
        spec["friction"] = round(_uniform(rng, MOVABLE_FRICTION_RANGE), 3)
    else:
        spec["friction"] = round(_uniform(rng, ELASTIC_FRICTION_RANGE), 3)
        spec["stiffness"] = round(_uniform(rng, STIFFNESS_RANGE), 1)
        spec["damping"] = round(_uniform(rng, DAMPING_RANGE), 2)
    return spec


def _polar(rng: np.random.Generator) -> np.ndarray:
    """A point [m] of the working region: TARGET_RADIUS_RANGE from the base axis, bearing within ±BEARING_LIMIT."""
    distance = _uniform(rng, TARGET_RADIUS_RANGE)
    bearing = _uniform(rng, (-BEARING_LIMIT, BEARING_LIMIT))
    return np.array([distance * math.cos(bearing), distance * math.sin(bearing)])


def _leg_normal(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    along = end - start
    return np.array([-along[1], along[0]]) / np.linalg.norm(along)


def _open_candidate(rng: np.random.Generator, radius: float, placed: list[dict[str, Any]],
                    legs: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """A centre [m] for a disc of ``radius`` [m]: in a wall beside a placed object, on the path, or anywhere."""
    mode = rng.random()
    if placed and mode < WALL_PROBABILITY:
        neighbour = placed[int(rng.integers(0, len(placed)))]
        centre = np.array([neighbour["x"], neighbour["y"]])
        start, end = min(legs, key=lambda leg: _segment_distance(centre, *leg))
        turn = _uniform(rng, (-WALL_TURN_LIMIT, WALL_TURN_LIMIT)) + (math.pi if rng.random() < 0.5 else 0.0)
        normal = _leg_normal(start, end)
        direction = np.array([normal[0] * math.cos(turn) - normal[1] * math.sin(turn),
                              normal[0] * math.sin(turn) + normal[1] * math.cos(turn)])
        return centre + (neighbour["radius"] + radius + _uniform(rng, WALL_GAP_RANGE)) * direction
    if mode < WALL_PROBABILITY + PATH_PROBABILITY or not placed:
        start, end = legs[int(rng.integers(0, len(legs)))]
        side = float(np.clip(rng.normal(0.0, SIDEWAYS_SIGMA), -SIDEWAYS_LIMIT, SIDEWAYS_LIMIT))
        return start + _uniform(rng, PATH_FRACTION_RANGE) * (end - start) + side * _leg_normal(start, end)
    return _polar(rng)


def _ring(rng: np.random.Generator, radii: list[float], least: float) -> tuple[float, np.ndarray]:
    """A ring of discs of ``radii`` [m] round a target: (distance [m] of their centres, bearings [rad] from the first).

    Neighbours i, i+1 are a gap g_i (drawn in WALL_GAP_RANGE) apart, surface to surface: their centres,
    both at distance d, subtend 2·asin((r_i + r_{i+1} + g_i) / 2d), and these angles sum to 2π; d is
    found by bisection, then raised to ``least`` [m] if below it (the gaps then widen evenly).
    """
    count = len(radii)
    chords = np.array([radii[i] + radii[(i + 1) % count] + _uniform(rng, WALL_GAP_RANGE) for i in range(count)])

    def angles(d: float) -> np.ndarray:
        return 2.0 * np.arcsin(np.minimum(1.0, chords / (2.0 * d)))

    low, high = float(chords.max()) / 2.0, float(chords.sum())  # sum of angles ≥ 2π at low, < 2π at high
    for _ in range(60):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if angles(middle).sum() > 2.0 * math.pi else (low, middle)
    distance = max(high, least)
    steps = angles(distance)
    steps += (2.0 * math.pi - steps.sum()) / count
    return distance, np.concatenate(([0.0], np.cumsum(steps[:-1])))


def _ring_candidate(rng: np.random.Generator, distance: float, bearing: float,
                    leg: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Centre [m] at ``distance`` [m] from the end of ``leg``, ``bearing`` [rad] (± RING_JITTER) past its start's."""
    start, target = leg
    facing = math.atan2(start[1] - target[1], start[0] - target[0])
    turn = facing + bearing + _uniform(rng, (-RING_JITTER, RING_JITTER))
    return target + distance * np.array([math.cos(turn), math.sin(turn)])


def _fits(centre: np.ndarray, radius: float, placed: list[dict[str, Any]], targets: list[tuple[float, float]],
          robot: RobotConfig, table: dict[str, Any]) -> bool:
    """Whether a disc at ``centre`` [m] of ``radius`` [m] keeps every clearance of the module docstring."""
    (cx, cy), (sx, sy) = table["center"], table["size"]
    if abs(centre[0] - cx) + radius > sx / 2 or abs(centre[1] - cy) + radius > sy / 2:
        return False
    tool = robot.tool.radius
    if math.hypot(centre[0], centre[1]) - radius < robot.reach.min_radius + CLEARANCE:
        return False  # where the arm's lower links stand: it would sweep through the object
    if math.dist(centre, robot.home_xy) < radius + tool + CLEARANCE:
        return False
    if any(math.dist(centre, t) < radius + tool + TARGET_TOLERANCE + CLEARANCE for t in targets):
        return False
    return all(math.dist(centre, (o["x"], o["y"])) >= radius + o["radius"] + CLEARANCE for o in placed)


def random_scenario_mapping(seed: int, objects: int | None = None, robot: RobotConfig | None = None) -> dict[str, Any]:
    """The raw scenario (as it would be written in YAML) that ``random_scenario`` validates."""
    if objects is not None and (isinstance(objects, bool) or not isinstance(objects, int)
                                or not 1 <= objects <= MAX_OBJECTS):
        raise GenerationError(f"objects = {objects!r}: expected an int from 1 to {MAX_OBJECTS}, or None")
    robot = robot or load_robot_config()
    rng = np.random.default_rng(seed)
    table = {"center": [0.6, 0.0], "size": [1.2, 0.9], "height": 0.0}
    targets = _draw_targets(rng, robot)
    count = objects if objects is not None else int(rng.integers(1, MAX_OBJECTS + 1))
    waypoints = [np.asarray(robot.home_xy, dtype=float)] + [np.asarray(t) for t in targets]
    legs = list(zip(waypoints[:-1], waypoints[1:]))
    specs = [_draw_object(rng, f"o{index + 1}") for index in range(count)]
    pocket = count >= POCKET_MIN_OBJECTS and rng.random() < POCKET_PROBABILITY
    radii = [spec["radius"] for spec in specs]
    distance, bearings = _ring(rng, radii, max(radii) + robot.tool.radius + TARGET_TOLERANCE + 2 * CLEARANCE)
    placed: list[dict[str, Any]] = []
    for index, spec in enumerate(specs):
        for attempt in range(_ATTEMPTS):
            if pocket and attempt < RING_ATTEMPTS:
                centre = _ring_candidate(rng, distance, float(bearings[index]), legs[-1])
            else:
                centre = _open_candidate(rng, spec["radius"], placed, legs)
            centre = np.round(centre, 4)  # rounded before the checks: the file holds these digits
            if _fits(centre, spec["radius"], placed, targets, robot, table):
                break
        else:  # pragma: no cover - six small discs always fit on the table
            raise GenerationError(f"seed {seed}: no place found for object {spec['name']} in {_ATTEMPTS} draws")
        position = {"x": float(centre[0]), "y": float(centre[1])}
        placed.append({"name": spec["name"], "kind": spec["kind"], **position, **spec})  # keys in the files' order
    return {
        "name": f"random_{seed}",
        "description": f"Random layout of seed {seed}: {count} object(s), {len(targets)} target(s).",
        "table": table,
        "objects": placed,
        "targets": [list(t) for t in targets],
        "target_tolerance": TARGET_TOLERANCE,
        "time_limit": TIME_LIMIT,
    }


def random_scenario(seed: int, objects: int | None = None, robot: RobotConfig | None = None) -> Scenario:
    """A validated random layout of seed ``seed`` with ``objects`` cylinders (1–6; None: drawn).

    robot: home p₀ [m], tool radius r_t [m] and reach annulus [m] (``config/robot.yaml`` by default).
    Ranges and placement rules: the module docstring. Raises GenerationError for a bad ``objects``.
    """
    robot = robot or load_robot_config()
    return parse_scenario(random_scenario_mapping(seed, objects, robot), robot.reach, source=f"random_scenario({seed})")


@dataclass(frozen=True)
class _Grid:
    """C_free on its grid: the component mask, cell centres xs (nx,), ys (ny,) [m], cell sides dx, dy [m]."""

    mask: np.ndarray
    xs: np.ndarray
    ys: np.ndarray
    dx: float
    dy: float

    def holds(self, point: tuple[float, float], tolerance: float) -> bool:
        """Whether a cell of the component has its centre within tolerance + ½ cell diagonal of ``point``."""
        near = tolerance + 0.5 * math.hypot(self.dx, self.dy)
        inside = (self.xs[:, None] - point[0]) ** 2 + (self.ys[None, :] - point[1]) ** 2 <= near**2
        return bool(np.any(self.mask & inside))


def _free_grid(scenario: Scenario, kinds: tuple[str, ...], robot: RobotConfig, resolution: float) -> _Grid:
    """C_free with the objects of ``kinds`` as obstacles, on the grid of ``free_space_grid``."""
    obstacles = [o for o in scenario.objects if o.kind in kinds]
    centres = np.array([(o.x, o.y) for o in obstacles], dtype=float).reshape(-1, 2)
    radii = np.array([o.radius for o in obstacles], dtype=float)
    mask, _ = free_space_grid(scenario.table, centres, radii, robot.tool.radius, robot.reach, robot.home_xy,
                              resolution, names=[o.name for o in obstacles])
    (cx, cy), (sx, sy), r_t = scenario.table.center, scenario.table.size, robot.tool.radius
    nx, ny = mask.shape  # cell (i, j) has its centre at (x0 + (i + ½)·dx, y0 + (j + ½)·dy)
    dx, dy = (sx - 2 * r_t) / nx, (sy - 2 * r_t) / ny
    xs = cx - sx / 2 + r_t + (np.arange(nx) + 0.5) * dx
    ys = cy - sy / 2 + r_t + (np.arange(ny) + 0.5) * dy
    return _Grid(mask, xs, ys, dx, dy)


def _targets_in(scenario: Scenario, grid: _Grid) -> bool:
    return all(grid.holds(target, scenario.target_tolerance) for target in scenario.targets)


def solvable(scenario: Scenario, robot: RobotConfig | None = None, resolution: float = DEFAULT_RESOLUTION) -> bool:
    """Whether every target lies in C_free(fixed objects): reachable once movable/elastic ones are pushed away.

    robot: home, tool radius [m] and reach (``config/robot.yaml`` by default); resolution: grid cell
    side [m]. Raises ``FreeSpaceError`` when the tool at home overlaps a fixed object.
    """
    return _targets_in(scenario, _free_grid(scenario, ("fixed",), robot or load_robot_config(), resolution))


def collision_free(scenario: Scenario, robot: RobotConfig | None = None,
                   resolution: float = DEFAULT_RESOLUTION) -> bool:
    """Whether every target lies in C_free(all objects): reachable without touching anything.

    Arguments as ``solvable``; raises ``FreeSpaceError`` when the tool at home overlaps an object.
    """
    return _targets_in(scenario, _free_grid(scenario, OBJECT_KINDS, robot or load_robot_config(), resolution))


def _segment_distance(point: np.ndarray, start: np.ndarray, end: np.ndarray) -> float:
    """Distance [m] from ``point`` to the segment start–end."""
    along = end - start
    t = float(np.clip(np.dot(point - start, along) / max(float(np.dot(along, along)), 1e-18), 0.0, 1.0))
    return float(np.linalg.norm(point - (start + t * along)))


def scenario_properties(scenario: Scenario, robot: RobotConfig | None = None,
                        resolution: float = DEFAULT_RESOLUTION) -> ScenarioProperties:
    """The ``ScenarioProperties`` of ``scenario`` (robot and resolution as in ``solvable``)."""
    robot = robot or load_robot_config()
    objects = scenario.objects
    kinds = {kind: sum(o.kind == kind for o in objects) for kind in OBJECT_KINDS}
    gaps = [math.dist((a.x, a.y), (b.x, b.y)) - a.radius - b.radius
            for i, a in enumerate(objects) for b in objects[i + 1:]]
    clearances = [math.dist((o.x, o.y), robot.home_xy) - o.radius - robot.tool.radius for o in objects]
    waypoints = [np.asarray(robot.home_xy, dtype=float)] + [np.asarray(t, dtype=float) for t in scenario.targets]
    path = {o.name: min(_segment_distance(np.array([o.x, o.y]), a, b) for a, b in zip(waypoints[:-1], waypoints[1:]))
            for o in objects}
    every, fixed = (_free_grid(scenario, kinds_, robot, resolution) for kinds_ in (OBJECT_KINDS, ("fixed",)))
    return ScenarioProperties(
        objects=len(objects),
        targets=len(scenario.targets),
        kinds=kinds,
        fixed_ratio=kinds["fixed"] / len(objects) if objects else 0.0,
        min_object_gap=min(gaps, default=math.inf),
        start_clearance=min(clearances, default=math.inf),
        path_distances=path,
        collision_free=_targets_in(scenario, every),
        solvable=_targets_in(scenario, fixed),
        free_area=float(np.count_nonzero(every.mask)) * every.dx * every.dy,
        free_area_fixed=float(np.count_nonzero(fixed.mask)) * fixed.dx * fixed.dy,
    )
