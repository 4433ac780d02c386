"""Free-motion space of the tool (imp_ros.evaluation.free_space): analytic areas within the grid's
error, pockets closed off by objects excluded, growth when an object is moved away, refusals that
name the bad value. ROS-free and fast.

Grid error: a cell is misread only where the boundary of C_free cuts it, so the area error is at
most the band of cells along the boundary, ≈ √2 · h · P (h the cell side, P the boundary length).
Along curved boundaries the errors of the cut cells cancel, so the tests ask for a tenth of
h · P; the measured errors are smaller still (e.g. 2·10⁻⁵ m² on the default table at 5 mm).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest
from scipy import integrate

from imp_ros import paths
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import Reach, Table, load_scenario
from imp_ros.evaluation.free_space import (
    FreeSpaceChange,
    FreeSpaceError,
    free_area,
    free_space_grid,
    free_space_growth,
    scenario_free_space,
)

ROBOT = load_robot_config()
TOOL = ROBOT.tool.radius  # m, 0.02
REACH = ROBOT.reach  # m, annulus 0.25 … 0.80
HOME = ROBOT.home_xy  # m, (0.40, 0.0)
TABLE = Table(center=(0.6, 0.0), size=(1.2, 0.9))  # the shipped scenarios' table
H = 0.005  # m, default cell side
RING_CENTRE = np.array([0.55, 0.15])  # m: ring and pocket inside the reach, away from the table edges


def grid_tolerance(perimeter: float, h: float = H) -> float:
    """Allowed area error [m²] of a region with boundary length ``perimeter`` [m] at cell side ``h`` [m]."""
    return 0.1 * perimeter * h


def rectangle_annulus_area(box: tuple[float, float, float, float], r_min: float, r_max: float) -> float:
    """Exact area [m²] of the rectangle x0..x1, y0..y1 [m] ∩ the annulus about the origin (quadrature of chords)."""
    x0, x1, y0, y1 = box

    def disc(radius: float) -> float:
        def chord(x: float) -> float:
            half = math.sqrt(max(radius**2 - x**2, 0.0))
            return max(0.0, min(y1, half) - max(y0, -half))

        return integrate.quad(chord, x0, x1, points=[p for p in (-radius, radius) if x0 < p < x1], limit=200)[0]

    return disc(r_max) - disc(r_min)


def ring(count: int = 8, ring_radius: float = 0.12, radius: float = 0.04) -> tuple[np.ndarray, np.ndarray]:
    """Object centres (count, 2) [m] and radii [m] on a circle about RING_CENTRE: apart from each other
    (gap 1.2 cm) but too close for the 4 cm wide tool to pass, so they close a pocket."""
    angles = 2.0 * np.pi * np.arange(count) / count
    centres = RING_CENTRE + ring_radius * np.column_stack([np.cos(angles), np.sin(angles)])
    return centres, np.full(count, radius)


def test_empty_table_area_is_the_shrunk_table_inside_the_reach_annulus() -> None:
    area = free_area(TABLE, [], [], TOOL, REACH, HOME)
    box = (0.0 + TOOL, 1.2 - TOOL, -0.45 + TOOL, 0.45 - TOOL)
    exact = rectangle_annulus_area(box, REACH.min_radius, REACH.max_radius)
    boundary_bound = 2 * (box[1] - box[0] + box[3] - box[2]) + 2 * math.pi * (REACH.min_radius + REACH.max_radius)
    assert area == pytest.approx(exact, abs=grid_tolerance(boundary_bound))


def test_annulus_inside_a_large_table_gives_its_analytic_area() -> None:
    table = Table(center=(0.0, 0.0), size=(2.0, 2.0))
    area = free_area(table, [], [], TOOL, REACH, (0.5, 0.0))
    exact = math.pi * (REACH.max_radius**2 - REACH.min_radius**2)
    assert area == pytest.approx(exact, abs=grid_tolerance(2 * math.pi * (REACH.min_radius + REACH.max_radius)))


def test_a_bare_max_reach_is_a_disc() -> None:
    table = Table(center=(0.0, 0.0), size=(2.0, 2.0))
    area = free_area(table, [], [], TOOL, 0.5, (0.1, 0.0))
    assert area == pytest.approx(math.pi * 0.5**2, abs=grid_tolerance(2 * math.pi * 0.5))


@pytest.mark.parametrize("offset", [0.0, 0.0013, 0.0027, 0.0041])  # m: the disc at several places relative to the cells
def test_one_object_far_from_everything_removes_its_disc_inflated_by_the_tool(offset: float) -> None:
    empty = free_area(TABLE, [], [], TOOL, REACH, HOME)
    radius = 0.05
    with_object = free_area(TABLE, [[0.55 + offset, 0.10 - offset]], [radius], TOOL, REACH, HOME)
    inflated = radius + TOOL
    assert empty - with_object == pytest.approx(math.pi * inflated**2, abs=grid_tolerance(2 * math.pi * inflated))


def test_a_ring_of_objects_excludes_the_pocket_it_encloses() -> None:
    centres, radii = ring()
    outside, cell_area = free_space_grid(TABLE, centres, radii, TOOL, REACH, HOME)
    pocket, _ = free_space_grid(TABLE, centres, radii, TOOL, REACH, RING_CENTRE)
    assert not np.any(outside & pocket)
    i = int((RING_CENTRE[0] - TOOL) / (1.16 / outside.shape[0]))
    j = int((RING_CENTRE[1] + 0.45 - TOOL) / (0.86 / outside.shape[1]))
    assert pocket[i, j] and not outside[i, j]
    pocket_area = pocket.sum() * cell_area
    assert pocket_area > math.pi * 0.05**2  # the pocket: about a disc of radius 0.12 − 0.06 m about the ring's centre

    # The two components together are the whole free space: the empty area minus the union of the
    # inflated discs, the union measured here independently by sampling at 0.5 mm.
    step = 0.0005
    axis = np.arange(-0.2, 0.2, step) + step / 2
    px, py = np.meshgrid(RING_CENTRE[0] + axis, RING_CENTRE[1] + axis, indexing="ij")
    covered = np.zeros(px.shape, dtype=bool)
    for (ox, oy), r in zip(centres, radii + TOOL):
        covered |= (px - ox) ** 2 + (py - oy) ** 2 < r**2
    union = covered.sum() * step**2
    empty = free_area(TABLE, [], [], TOOL, REACH, HOME)
    boundary = 2 * math.pi * (radii[0] + TOOL) * len(radii)  # bound on the union's boundary length
    assert outside.sum() * cell_area + pocket_area == pytest.approx(empty - union, abs=grid_tolerance(boundary))


def test_moving_an_object_out_of_the_ring_opens_the_pocket_and_the_space_grows() -> None:
    centres, radii = ring()
    before = free_area(TABLE, centres, radii, TOOL, REACH, HOME)
    pocket = free_area(TABLE, centres, radii, TOOL, REACH, RING_CENTRE)
    moved = centres.copy()
    moved[4] = (1.05, 0.35)  # the object nearest home pushed beyond the reach, still on the table
    after = free_area(TABLE, moved, radii, TOOL, REACH, HOME)
    assert after - before > pocket
    growth = free_space_growth(before, after)
    assert growth > 0
    assert growth == pytest.approx((after - before) / before * 100.0)


def test_growth_is_relative_to_the_space_before() -> None:
    assert free_space_growth(0.8, 1.1) == pytest.approx(37.5)  # the paper's cabinet figure
    assert free_space_growth(0.5, 0.5) == 0.0
    assert free_space_growth(0.5, 0.25) == pytest.approx(-50.0)


def test_refining_the_grid_converges_to_the_analytic_area() -> None:
    radius, inflated = 0.05, 0.05 + TOOL
    box = (TOOL, 1.2 - TOOL, -0.45 + TOOL, 0.45 - TOOL)
    exact = rectangle_annulus_area(box, REACH.min_radius, REACH.max_radius) - math.pi * inflated**2
    errors = []
    for h in (0.01, 0.005, 0.0025, 0.00125):
        errors.append(abs(free_area(TABLE, [[0.55, 0.10]], [radius], TOOL, REACH, HOME, h) - exact))
    circles = REACH.min_radius + REACH.max_radius + inflated
    boundary_bound = 2 * (box[1] - box[0] + box[3] - box[2]) + 2 * math.pi * circles
    for h, error in zip((0.01, 0.005, 0.0025, 0.00125), errors):
        assert error <= grid_tolerance(boundary_bound, h)
    assert max(errors[2:]) < max(errors[:2])
    assert errors[-1] < 1e-4


def test_a_40k_cell_grid_takes_under_50_ms() -> None:
    table = Table(center=(0.5, 0.0), size=(1.0, 1.0))
    rng = np.random.default_rng(7)
    centres = rng.uniform((0.1, -0.45), (0.9, 0.45), size=(15, 2))
    centres = centres[np.hypot(centres[:, 0] - 0.3, centres[:, 1]) > 0.12]
    radii = np.full(len(centres), 0.04)
    mask, _ = free_space_grid(table, centres, radii, 0.0, 2.0, (0.3, 0.0))
    assert mask.size == 200 * 200
    best = math.inf
    for _ in range(5):
        started = time.perf_counter()
        free_space_grid(table, centres, radii, 0.0, 2.0, (0.3, 0.0))
        best = min(best, time.perf_counter() - started)
    assert best < 0.050


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"centres": [[0.9, 0.3], [math.nan, 0.1]], "radii": [0.03, 0.03]}, "centres[1] = [nan, 0.1]"),
        ({"centres": [[0.9, 0.3]], "radii": [-0.01]}, "radii[0] = -0.01"),
        ({"centres": [[0.9, 0.3]], "radii": [math.inf]}, "radii[0] = inf"),
        ({"centres": [[0.9, 0.3]], "radii": [0.03, 0.03]}, "radii: expected shape (1,)"),
        ({"centres": [[0.41, 0.01]], "radii": [0.03]}, "start = (0.4, 0.0) m is inside object 0"),
        ({"start": (0.40, 0.44)}, "start = (0.4, 0.44) m is off the table"),
        ({"start": (0.10, 0.0)}, "start = (0.1, 0.0) m is out of reach"),
        ({"start": (math.nan, 0.0)}, "start = [nan, 0.0]"),
        ({"resolution": 0.0}, "resolution = 0.0 m: must be > 0"),
        ({"resolution": -0.005}, "resolution = -0.005 m: must be > 0"),
        ({"resolution": math.inf}, "resolution: expected a finite number, got inf"),
        ({"tool_radius": -0.02}, "tool_radius = -0.02 m"),
        ({"tool_radius": 0.5}, "tool_radius = 0.5 m: the tool does not fit"),
        ({"reach": Reach(0.9, 0.8)}, "max radius 0.8 m must be greater than the min radius 0.9 m"),
        ({"reach": math.nan}, "reach: expected a finite number, got nan"),
    ],
)
def test_bad_input_is_refused_with_a_message_naming_the_value(changes: dict[str, object], message: str) -> None:
    arguments: dict[str, object] = {
        "table": TABLE, "centres": [], "radii": [], "tool_radius": TOOL, "reach": REACH, "start": HOME,
        "resolution": H,
    }
    arguments.update(changes)
    with pytest.raises(FreeSpaceError) as caught:
        free_space_grid(**arguments)  # type: ignore[arg-type]
    assert isinstance(caught.value, ValueError)
    assert message in str(caught.value)


def test_growth_without_space_before_is_refused() -> None:
    with pytest.raises(FreeSpaceError, match=r"before = 0.0 m²"):
        free_space_growth(0.0, 0.3)
    with pytest.raises(FreeSpaceError, match=r"after: expected a finite number, got nan"):
        free_space_growth(0.3, math.nan)


def test_scenario_growth_when_the_movable_cylinder_is_pushed_out_of_reach() -> None:
    scenario = load_scenario(paths.repo_root() / "config" / "scenarios" / "three_objects.yaml", REACH)
    final = {obj.name: (obj.x, obj.y) for obj in scenario.objects}
    unchanged = scenario_free_space(scenario, final, TOOL, REACH, HOME)
    assert isinstance(unchanged, FreeSpaceChange)
    assert unchanged.after_m2 == unchanged.before_m2 and unchanged.growth_percent == 0.0

    final["c1"] = (1.05, 0.35)  # from (0.55, 0.10): beyond the 0.80 m reach, still on the table
    change = scenario_free_space(scenario, final, TOOL, REACH, HOME)
    inflated = 0.05 + TOOL
    assert change.before_m2 == unchanged.before_m2
    gained = change.after_m2 - change.before_m2
    assert gained == pytest.approx(math.pi * inflated**2, abs=grid_tolerance(2 * math.pi * inflated))
    assert change.growth_percent == pytest.approx(free_space_growth(change.before_m2, change.after_m2))
    assert change.growth_percent > 0


def test_scenario_final_poses_must_name_exactly_the_scenario_objects() -> None:
    scenario = load_scenario(paths.repo_root() / "config" / "scenarios" / "three_objects.yaml", REACH)
    final = {obj.name: (obj.x, obj.y) for obj in scenario.objects}
    with pytest.raises(FreeSpaceError, match=r"no final pose for \['e1'\]"):
        scenario_free_space(scenario, {k: v for k, v in final.items() if k != "e1"}, TOOL, REACH, HOME)
    with pytest.raises(FreeSpaceError, match=r"\['ghost'\] are not objects"):
        scenario_free_space(scenario, {**final, "ghost": (0.5, 0.3)}, TOOL, REACH, HOME)
    with pytest.raises(FreeSpaceError, match=r"final_poses\['c1'\]\[1\]: expected a finite number, got nan"):
        scenario_free_space(scenario, {**final, "c1": (0.5, math.nan)}, TOOL, REACH, HOME)
    with pytest.raises(FreeSpaceError, match=r"is inside object 0 \(c1\)"):
        scenario_free_space(scenario, {**final, "c1": HOME}, TOOL, REACH, HOME)
    # c1 pushed onto the home pose: the "after" space is grown from another point, e.g. the tool's final position
    pushed = scenario_free_space(scenario, {**final, "c1": HOME}, TOOL, REACH, HOME, start_after=scenario.targets[0])
    assert pushed.after_m2 == pytest.approx(pushed.before_m2, abs=grid_tolerance(4 * math.pi * (0.05 + TOOL)))


def test_module_imports_without_rclpy() -> None:
    code = "import sys, imp_ros.evaluation.free_space; print(__import__('json').dumps('rclpy' in sys.modules))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=30)
    assert json.loads(result.stdout) is False
