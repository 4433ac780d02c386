"""Surface points of the objects from the taxels' proximity readings (paper III-A, the object domain 𝒪).

A taxel i at W_p_i [m] with unit outward normal W_n_i that reads a proximity d_i [m] saw a surface at

    s_i = W_p_i + d_i · W_n_i                                   (world frame, m)

The objects are vertical cylinders standing on the table (the paper's objects are "defined by plane
geometry and augmented by the Z-axis direction"), so their outline in the 2D world 𝒲 is the
horizontal projection (s_x, s_y) of the points on their sides. Readings that are not such points
are rejected, each kind counted:

- invalid: d NaN or < 0, a position or normal that is not finite (a broken taxel, a bad frame), or
  a taxel the caller marks not valid (``valid``: the VALID bit of ``TaxelReading.status``; a stale
  reading, whose status is 0, gives no points at all);
- nothing: d = +inf, nothing within the taxel's range (the normal case, not an error);
- table: s_z within ``table_tolerance`` of the table top z_table, or below it (the tool's tip disc
  and the forearm see the table);
- steep: a ray more than ``max_ray_slope`` from horizontal (|n_z| > sin(max_ray_slope)): such rays
  meet horizontal surfaces (the table, an object's top), whose points lie inside the outline, not on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TABLE_TOLERANCE = 0.01  # m: a hit this close to the table top is the table
MAX_RAY_SLOPE = np.radians(45.0)  # rad from horizontal


class ProximityInputError(ValueError):
    """Taxel arrays of the wrong shape, or a non-finite table height; the message says which."""


@dataclass(frozen=True)
class SurfacePoints:
    """The object-side points of one reading and what was rejected, by kind (counts)."""

    points: np.ndarray  # (k, 2) m, (s_x, s_y) in the world frame
    heights: np.ndarray  # (k,) m, s_z
    taxels: np.ndarray  # (k,) int, the row of each point's taxel in the reading
    invalid: int
    table: int
    steep: int


def surface_points(
    positions: np.ndarray,
    normals: np.ndarray,
    proximity: np.ndarray,
    z_table: float,
    valid: np.ndarray | None = None,
    table_tolerance: float = TABLE_TOLERANCE,
    max_ray_slope: float = MAX_RAY_SLOPE,
) -> SurfacePoints:
    """Object-side points s_i = p_i + d_i n_i [m] of N taxels (positions (N, 3) m, normals (N, 3),
    proximity (N,) m, optional ``valid`` (N,) bool), projected on the table plane; z_table [m] is the
    table top's height."""
    positions, normals, proximity = (np.asarray(a, dtype=float) for a in (positions, normals, proximity))
    n = proximity.shape[0] if proximity.ndim == 1 else -1
    valid = np.ones(max(n, 0), dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    if proximity.ndim != 1 or positions.shape != (n, 3) or normals.shape != (n, 3) or valid.shape != (n,):
        raise ProximityInputError(f"expected positions (N, 3), normals (N, 3), proximity (N,), valid (N,); got "
                                  f"{positions.shape}, {normals.shape}, {proximity.shape}, {valid.shape}")
    if not np.isfinite(z_table):
        raise ProximityInputError(f"z_table: expected a finite height [m], got {z_table!r}")
    pose_ok = np.isfinite(positions).all(axis=1) & np.isfinite(normals).all(axis=1)
    reading_ok = proximity >= 0.0  # False for NaN
    invalid = ~(pose_ok & reading_ok & valid)
    near = ~invalid & np.isfinite(proximity)
    steep = near & (np.abs(normals[:, 2]) > np.sin(max_ray_slope))
    seen = positions[near] + proximity[near, None] * normals[near]
    table = np.zeros_like(near)
    table[near] = seen[:, 2] < z_table + table_tolerance
    keep = near & ~steep & ~table
    hits = positions[keep] + proximity[keep, None] * normals[keep]
    return SurfacePoints(points=hits[:, :2], heights=hits[:, 2], taxels=np.flatnonzero(keep),
                         invalid=int(invalid.sum()), table=int(table.sum()), steep=int((steep & ~table).sum()))
