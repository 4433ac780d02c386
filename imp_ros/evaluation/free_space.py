"""Free-motion space of the tool on the table: its area [m²] before and after a run, and the growth [%].

Paper: section VI (cabinet scenario, Fig. 10) reports that I-MP "expanded the free motion space by
37.5 %" through interaction, without defining how that space is measured. Our reading, on this
project's planar world (the tool tip moves in the plane ``tool_height`` above the table; objects
are upright cylinders, i.e. discs in that plane):

    C_free = { p ∈ ℝ² :  |p_x − c_x| ≤ s_x/2 − r_t,  |p_y − c_y| ≤ s_y/2 − r_t   (tool disc on the table)
                         r_min ≤ ‖p‖ ≤ r_max                                   (reach annulus about the base axis)
                         ‖p − o_i‖ ≥ r_i + r_t  for every object i }           (tool disc overlaps no object)

    free motion space  F = area of the connected component of C_free that contains the tool's start p₀

with p the tool centre [m] in the world frame (origin on the base axis), (c_x, c_y) and (s_x, s_y)
the table's centre and size [m], r_t the tool radius [m], [r_min, r_max] the reach annulus [m] of
``config/robot.yaml`` (the tool centre must lie in it; it is not shrunk by r_t), o_i and r_i the
true centre and radius [m] of object i. A pocket of C_free closed off by objects counts for
nothing: the tool cannot get there without moving something. The growth of a run is
(F_after − F_before) / F_before · 100 [%], with F_after from the objects' final true poses.

How it is computed: C_free is rasterised on a grid of square-ish cells (side ≤ ``resolution``) that
tiles the table shrunk by r_t exactly; a cell is free when its centre is in C_free; the component is
``scipy.ndimage.label`` with 4-connectivity (cells sharing an edge), so two cells touching only at
a corner do not join. The area error is of the order of the boundary length × the cell side (cells
cut by the boundary); a passage narrower than about one cell may read as closed. Everything is
vectorised: a 1 m × 1 m table at 5 mm (40 000 cells) takes about a millisecond.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from imp_ros.core.scenario import Reach, Scenario, Table

DEFAULT_RESOLUTION = 0.005  # m, grid cell side


class FreeSpaceError(ValueError):
    """Input the free-space computation cannot use; the message names the offending value."""


@dataclass(frozen=True)
class FreeSpaceChange:
    """Free-motion space before and after a run: areas [m²] and growth [%] (the paper's +37.5 %)."""

    before_m2: float
    after_m2: float
    growth_percent: float


def _finite(value: object, where: str) -> float:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise FreeSpaceError(f"{where}: expected a finite number, got {value!r}") from None
    if not math.isfinite(number):
        raise FreeSpaceError(f"{where}: expected a finite number, got {number}")
    return number


def _reach_radii(reach: Reach | float) -> tuple[float, float]:
    """(r_min, r_max) [m] of a Reach annulus, or (0, reach) for a bare maximum reach [m]."""
    if isinstance(reach, Reach):
        low, high = _finite(reach.min_radius, "reach.min_radius"), _finite(reach.max_radius, "reach.max_radius")
    else:
        low, high = 0.0, _finite(reach, "reach")
    if low < 0:
        raise FreeSpaceError(f"reach.min_radius = {low} m: must be >= 0")
    if high <= low:
        raise FreeSpaceError(f"reach: max radius {high} m must be greater than the min radius {low} m")
    return low, high


def _objects(centres: object, radii: object, names: Sequence[str] | None) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Centres (m, 2) [m] and radii (m,) [m] as float arrays, checked; a label per object for messages."""
    c = np.asarray(centres, dtype=float)
    r = np.asarray(radii, dtype=float)
    if c.size == 0 and r.size == 0:
        return np.zeros((0, 2)), np.zeros(0), []
    if c.ndim != 2 or c.shape[1] != 2:
        raise FreeSpaceError(f"centres: expected an array of shape (m, 2) [m], got shape {c.shape}")
    if r.shape != (c.shape[0],):
        raise FreeSpaceError(f"radii: expected shape ({c.shape[0]},) to match the centres, got {r.shape}")
    if names is not None and len(names) != len(r):
        raise FreeSpaceError(f"names: {len(names)} given for {len(r)} objects")
    if names is None:
        labels = [f"object {i}" for i in range(len(r))]
    else:
        labels = [f"object {i} ({name})" for i, name in enumerate(names)]
    bad = np.flatnonzero(~np.isfinite(c).all(axis=1))
    if bad.size:
        i = int(bad[0])
        raise FreeSpaceError(f"centres[{i}] = {c[i].tolist()}: {labels[i]} has a non-finite centre")
    bad = np.flatnonzero(~np.isfinite(r) | (r < 0))
    if bad.size:
        i = int(bad[0])
        raise FreeSpaceError(f"radii[{i}] = {r[i]}: {labels[i]} needs a finite radius >= 0 m")
    return c, r, labels


def _table_box(table: Table, tool_radius: float) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) [m]: the table top shrunk by the tool radius, where the tool centre may go."""
    cx, cy = _finite(table.center[0], "table.center[0]"), _finite(table.center[1], "table.center[1]")
    sx, sy = _finite(table.size[0], "table.size[0]"), _finite(table.size[1], "table.size[1]")
    if sx <= 0 or sy <= 0:
        raise FreeSpaceError(f"table.size = ({sx}, {sy}) m: both sides must be > 0")
    hx, hy = sx / 2.0 - tool_radius, sy / 2.0 - tool_radius
    if hx <= 0 or hy <= 0:
        raise FreeSpaceError(f"tool_radius = {tool_radius} m: the tool does not fit on the {sx} × {sy} m table")
    return cx - hx, cx + hx, cy - hy, cy + hy


def _check_start(
    start: np.ndarray, box: tuple[float, float, float, float], reach: tuple[float, float],
    centres: np.ndarray, inflated: np.ndarray, labels: list[str], tool_radius: float,
) -> None:
    """Raise FreeSpaceError unless the start [m] is in C_free (exactly, not on the grid)."""
    x, y = float(start[0]), float(start[1])
    x0, x1, y0, y1 = box
    if not (x0 <= x <= x1 and y0 <= y <= y1):
        raise FreeSpaceError(
            f"start = ({x}, {y}) m is off the table: the tool (radius {tool_radius} m) must stay within "
            f"x ∈ [{x0:.4f}, {x1:.4f}], y ∈ [{y0:.4f}, {y1:.4f}] m"
        )
    distance = math.hypot(x, y)
    if not reach[0] <= distance <= reach[1]:
        raise FreeSpaceError(
            f"start = ({x}, {y}) m is out of reach: {distance:.4f} m from the base axis, "
            f"outside [{reach[0]}, {reach[1]}] m"
        )
    if centres.size:
        gaps = np.hypot(centres[:, 0] - x, centres[:, 1] - y) - inflated
        i = int(np.argmin(gaps))
        if gaps[i] < 0:
            raise FreeSpaceError(
                f"start = ({x}, {y}) m is inside {labels[i]} at {centres[i].tolist()} m: the tool "
                f"(radius {tool_radius} m) overlaps it by {-gaps[i]:.4f} m"
            )


def free_space_grid(
    table: Table,
    centres: object,
    radii: object,
    tool_radius: float,
    reach: Reach | float,
    start: object,
    resolution: float = DEFAULT_RESOLUTION,
    *,
    names: Sequence[str] | None = None,
) -> tuple[np.ndarray, float]:
    """The free-motion space F on a grid: (mask, cell_area [m²]); see the module docstring for F.

    table: the table top (centre, size [m]). centres: (m, 2) object centres [m], world frame; radii:
    (m,) object radii [m] (true poses). tool_radius: r_t [m]. reach: the annulus [m] the tool centre
    works in (``RobotConfig.reach``), or a bare maximum reach [m] (minimum 0). start: (2,) tool
    centre [m] the component is grown from (the home pose). resolution: largest cell side [m].
    names: optional object names, used in error messages only.

    mask[i, j] is True for the cells of the component of C_free containing ``start``; cell (i, j)
    has its centre at (x0 + (i + ½)·dx, y0 + (j + ½)·dy), x0 = c_x − s_x/2 + r_t, y0 likewise, and
    dx·dy = cell_area; the grid tiles the table shrunk by r_t. When the start's own cell reads as
    blocked (start within a cell of an obstacle), the nearest free cell of its 3 × 3 neighbourhood
    seeds the component; if there is none the mask is empty.

    Raises FreeSpaceError for non-finite values, negative radii, a tool wider than the table, a bad
    reach, resolution ≤ 0, or a start off the table, out of reach or with the tool overlapping an object.
    """
    h = _finite(resolution, "resolution")
    if h <= 0:
        raise FreeSpaceError(f"resolution = {h} m: must be > 0")
    r_t = _finite(tool_radius, "tool_radius")
    if r_t < 0:
        raise FreeSpaceError(f"tool_radius = {r_t} m: must be >= 0")
    r_min, r_max = _reach_radii(reach)
    c, r, labels = _objects(centres, radii, names)
    p0 = np.asarray(start, dtype=float)
    if p0.shape != (2,):
        raise FreeSpaceError(f"start: expected (x, y) [m], got shape {p0.shape}")
    if not np.isfinite(p0).all():
        raise FreeSpaceError(f"start = {p0.tolist()}: expected finite (x, y) [m]")
    box = _table_box(table, r_t)
    inflated = r + r_t  # object discs grown by the tool: the tool centre must stay outside them
    _check_start(p0, box, (r_min, r_max), c, inflated, labels, r_t)

    x0, x1, y0, y1 = box
    nx, ny = max(1, math.ceil((x1 - x0) / h)), max(1, math.ceil((y1 - y0) / h))
    if nx * ny > 50_000_000:
        raise FreeSpaceError(f"resolution = {h} m: {nx} × {ny} cells is too fine a grid for this table")
    dx, dy = (x1 - x0) / nx, (y1 - y0) / ny
    xs = x0 + (np.arange(nx) + 0.5) * dx
    ys = y0 + (np.arange(ny) + 0.5) * dy

    # Reach annulus: r_min² ≤ x² + y² ≤ r_max² (table bounds hold by construction of the grid).
    d2 = xs[:, None] ** 2 + ys[None, :] ** 2
    free = (d2 >= r_min**2) & (d2 <= r_max**2)
    # Objects: ‖p − o_i‖ < r_i + r_t is blocked; each disc only touches the cells of its bounding box.
    for (ox, oy), rad in zip(c, inflated):
        i0, i1 = np.searchsorted(xs, [ox - rad, ox + rad])
        j0, j1 = np.searchsorted(ys, [oy - rad, oy + rad])
        if i0 < i1 and j0 < j1:
            inside = (xs[i0:i1, None] - ox) ** 2 + (ys[None, j0:j1] - oy) ** 2 < rad**2
            free[i0:i1, j0:j1] &= ~inside

    labelled, _ = ndimage.label(free)  # default structure: 4-connectivity
    i = min(nx - 1, int((p0[0] - x0) / dx))
    j = min(ny - 1, int((p0[1] - y0) / dy))
    seed = int(labelled[i, j])
    if seed == 0:
        near = [(float(np.hypot(xs[a] - p0[0], ys[b] - p0[1])), int(labelled[a, b]))
                for a in range(max(0, i - 1), min(nx, i + 2)) for b in range(max(0, j - 1), min(ny, j + 2))
                if labelled[a, b]]
        seed = min(near)[1] if near else 0
    mask = labelled == seed if seed else np.zeros_like(free)
    return mask, dx * dy


def free_area(
    table: Table,
    centres: object,
    radii: object,
    tool_radius: float,
    reach: Reach | float,
    start: object,
    resolution: float = DEFAULT_RESOLUTION,
    *,
    names: Sequence[str] | None = None,
) -> float:
    """F [m²]: area of the free-motion space reachable from ``start``; arguments as ``free_space_grid``."""
    mask, cell_area = free_space_grid(table, centres, radii, tool_radius, reach, start, resolution, names=names)
    return float(np.count_nonzero(mask)) * cell_area


def free_space_growth(before: float, after: float) -> float:
    """Growth [%] of the free-motion space: (after − before) / before × 100, areas in m² (paper: +37.5 %)."""
    b, a = _finite(before, "before"), _finite(after, "after")
    if b <= 0:
        raise FreeSpaceError(f"before = {b} m²: the growth needs a free space before the run > 0")
    if a < 0:
        raise FreeSpaceError(f"after = {a} m²: an area cannot be negative")
    return (a - b) / b * 100.0


def scenario_free_space(
    scenario: Scenario,
    final_poses: Mapping[str, tuple[float, float]],
    tool_radius: float,
    reach: Reach | float,
    start: object,
    resolution: float = DEFAULT_RESOLUTION,
    start_after: object | None = None,
) -> FreeSpaceChange:
    """F before (the scenario's initial object poses) and after (``final_poses``), and the growth.

    final_poses: object name → final true (x, y) [m] (e.g. ``RunTrace.object_end``); it must name
    every object of the scenario and no other. tool_radius [m], reach (annulus or max [m]) and start
    (tool home (x, y) [m]) as in ``free_space_grid``; the radii are the scenario's. start_after: the
    point the "after" component is grown from, ``start`` by default (pass e.g. the final tool
    position if an object may have been pushed onto the home pose).
    """
    names = [obj.name for obj in scenario.objects]
    unknown = sorted(set(final_poses) - set(names))
    if unknown:
        raise FreeSpaceError(f"final_poses: {unknown} are not objects of scenario {scenario.name!r} (it has {names})")
    missing = [name for name in names if name not in final_poses]
    if missing:
        raise FreeSpaceError(f"final_poses: no final pose for {missing} of scenario {scenario.name!r}")
    final: list[tuple[float, float]] = []
    for name in names:
        pose = final_poses[name]
        if not isinstance(pose, (Sequence, np.ndarray)) or len(pose) != 2:
            raise FreeSpaceError(f"final_poses[{name!r}] = {pose!r}: expected (x, y) [m]")
        final.append((_finite(pose[0], f"final_poses[{name!r}][0]"), _finite(pose[1], f"final_poses[{name!r}][1]")))
    radii = np.array([obj.radius for obj in scenario.objects])
    initial = np.array([(obj.x, obj.y) for obj in scenario.objects]).reshape(-1, 2)
    before = free_area(scenario.table, initial, radii, tool_radius, reach, start, resolution, names=names)
    after = free_area(
        scenario.table, np.array(final).reshape(-1, 2), radii, tool_radius, reach,
        start if start_after is None else start_after, resolution, names=names,
    )
    return FreeSpaceChange(before, after, free_space_growth(before, after))
