"""Taxel placement on skin patches: the generator behind ``config/skin/layout.yaml``.

A patch is a regular grid of taxels on one link, described in that link's frame J. Around the
axis a, per_ring taxels sit at the centres of equal slices of an arc of width `arc` centred on
`angle`: θ_j = angle + arc·((j + ½)/per_ring − ½), measured from e₁, the link axis (x, then y,
then z) least aligned with a, made orthogonal to a, towards e₂ = a × e₁. An arc short of 2π
leaves out the side of a link that faces its neighbour across a joint.

    cylinder   rings × per_ring taxels on the side of the cylinder (center c, unit axis a, radius r,
               axial extent `length`): ring k at s_k = ((k + ½)/rings − ½)·length along a, taxel
               (k, j) at c + s_k a + r u_j, u_j = cos θ_j e₁ + sin θ_j e₂; normal u_j.
    hull       the same grid of rays c + s_k a + t u_j (t ≥ 0), each taxel where its ray leaves the
               convex hull of the link's collision mesh — the surface PyBullet collides with (its
               contact surface lies 1 mm further out, the collision margin); normal = that hull
               facet's outward normal.
    disc       one taxel at the centre c, then `rings` rings of per_ring taxels at radii r·k/rings,
               at c + r_k u_j on the plane through c normal to a; normal a.

Taxel k of the patch with id block b gets id 1000·b + k, counted ring by ring (the disc's centre
first), so ids stay stable when other patches are added or reordered.
"""

from __future__ import annotations

import math
import struct
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull

from imp_ros.core.robot_description import ToolSpec, robot_urdf_text
from imp_ros.core.skin.layout import SkinLayout, robot_link_names
from imp_ros.core.yaml_file import finite_number, integer_in, parse_file, vector3

SHAPES = ("cylinder", "hull", "disc")
IDS_PER_BLOCK = 1000
MAX_BLOCK = 4_000_000  # 1000 · block stays below 2³²
_SHAPE_KEYS = {
    "cylinder": {"center", "axis", "radius", "length", "rings", "per_ring"},
    "hull": {"center", "axis", "length", "rings", "per_ring"},
    "disc": {"center", "axis", "radius", "rings", "per_ring"},
}
_COMMON_KEYS = {"name", "block", "link", "shape"}
_OPTIONAL_KEYS = {"angle_deg", "arc_deg", "proximity_range", "force_range"}
_RANGE_KEYS = ("proximity_range", "force_range")
_STL_HEADER = 84  # bytes: 80 of text, then the uint32 triangle count
_STL_TRIANGLE = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])
_INSIDE_MARGIN = 1e-4  # m: a hull ray must start at least this far inside the hull


class PatchError(ValueError):
    """A patch file or patch that cannot be placed; the message names the file and the patch."""


class MeshError(ValueError):
    """A link's collision mesh that cannot be used as a skin surface; the message names the file."""


@dataclass(frozen=True)
class Patch:
    """One validated patch (link frame, SI units, angle in rad)."""

    name: str
    block: int
    link: str
    shape: str
    center: np.ndarray  # (3,) m
    axis: np.ndarray  # (3,) unit
    rings: int
    per_ring: int
    angle: float  # rad, middle of the arc
    arc: float  # rad, in (0, 2π]
    proximity_range: float  # m
    force_range: float  # N
    radius: float | None = None  # m, cylinder and disc
    length: float | None = None  # m, cylinder and hull

    @property
    def count(self) -> int:
        """Number of taxels of the patch."""
        return self.rings * self.per_ring + (1 if self.shape == "disc" else 0)


# --- the patch file ---------------------------------------------------------------------------
def _number(value: Any, where: str, positive: bool = False) -> float:
    return finite_number(value, where, PatchError, positive)


def _count(value: Any, where: str, low: int, high: int) -> int:
    return integer_in(value, where, low, high, PatchError)


def _vector(value: Any, where: str) -> np.ndarray:
    return vector3(value, where, PatchError)


def _unit(value: Any, where: str) -> np.ndarray:
    vector = _vector(value, where)
    norm = float(np.linalg.norm(vector))
    if norm < 1e-9:
        raise PatchError(f"{where}: must not be the zero vector")
    return vector / norm


def _parse_patch(raw: Any, index: int, defaults: dict[str, float], links: frozenset[str]) -> Patch:
    where = f"patches[{index}]"
    if not isinstance(raw, dict):
        raise PatchError(f"{where}: expected a mapping, got {type(raw).__name__}")
    name = raw.get("name")
    if not isinstance(name, str) or not name:
        raise PatchError(f"{where}.name: expected a non-empty string, got {name!r}")
    where = f"patches[{index}] ({name})"
    shape = raw.get("shape")
    if shape not in SHAPES:
        raise PatchError(f"{where}.shape: expected one of {list(SHAPES)}, got {shape!r}")
    required = _COMMON_KEYS | _SHAPE_KEYS[shape]
    missing = sorted(required - set(raw))
    unknown = sorted(set(map(str, raw)) - required - _OPTIONAL_KEYS)
    if missing or unknown:
        raise PatchError(f"{where}: a {shape} patch is missing {missing}, has unknown {unknown}; "
                         f"it takes {sorted(required)} and optionally {sorted(_OPTIONAL_KEYS)}")
    if raw["link"] not in links:
        raise PatchError(f"{where}.link: {raw['link']!r} is not a link of the robot description")
    ranges = {key: _number(raw.get(key, defaults.get(key)), f"{where}.{key}", positive=True) for key in _RANGE_KEYS}
    patch = Patch(
        name=name,
        block=_count(raw["block"], f"{where}.block", 0, MAX_BLOCK),
        link=raw["link"],
        shape=shape,
        center=_vector(raw["center"], f"{where}.center"),
        axis=_unit(raw["axis"], f"{where}.axis"),
        rings=_count(raw["rings"], f"{where}.rings", 1, IDS_PER_BLOCK),
        per_ring=_count(raw["per_ring"], f"{where}.per_ring", 1, IDS_PER_BLOCK),
        angle=math.radians(_number(raw.get("angle_deg", 0.0), f"{where}.angle_deg")),
        arc=math.radians(_number(raw.get("arc_deg", 360.0), f"{where}.arc_deg", positive=True)),
        radius=_number(raw["radius"], f"{where}.radius", positive=True) if "radius" in raw else None,
        length=_number(raw["length"], f"{where}.length", positive=True) if "length" in raw else None,
        **ranges,
    )
    if patch.arc > 2.0 * math.pi:
        raise PatchError(f"{where}.arc_deg: must be at most 360, got {raw['arc_deg']!r}")
    if patch.count > IDS_PER_BLOCK:
        raise PatchError(f"{where}: {patch.count} taxels, more than the {IDS_PER_BLOCK} ids of a block")
    return patch


def parse_patches(raw: Any, links: frozenset[str] | None = None) -> tuple[Patch, ...]:
    """Validate a patch mapping (``defaults:`` and ``patches:``, as loaded from YAML); raise PatchError."""
    if not isinstance(raw, dict) or not set(map(str, raw)) <= {"defaults", "patches"}:
        raise PatchError("expected a mapping with the keys 'patches' and optionally 'defaults'")
    defaults = raw.get("defaults") or {}
    if not isinstance(defaults, dict) or not set(map(str, defaults)) <= set(_RANGE_KEYS):
        raise PatchError(f"defaults: expected a mapping of {list(_RANGE_KEYS)}, got {defaults!r}")
    rows = raw.get("patches")
    if not isinstance(rows, list) or not rows:
        raise PatchError("patches: expected a non-empty list of patches")
    patches = tuple(_parse_patch(row, i, defaults, links or robot_link_names()) for i, row in enumerate(rows))
    blocks: dict[int, str] = {}
    for patch in patches:
        if patch.block in blocks:
            raise PatchError(f"patch {patch.name!r}: block {patch.block} is already used by patch "
                             f"{blocks[patch.block]!r}")
        blocks[patch.block] = patch.name
    return patches


def load_patches(path: Path) -> tuple[Patch, ...]:
    """Read and validate a patch YAML file; every problem raises PatchError naming ``path``."""
    return parse_file(path, PatchError, "the patches", parse_patches)


# --- collision surfaces -----------------------------------------------------------------------
def read_binary_stl(path: Path) -> np.ndarray:
    """Vertices [m] (3T, 3) of the T triangles of a binary STL file."""
    data = Path(path).read_bytes()
    if len(data) < _STL_HEADER:
        raise MeshError(f"{path}: {len(data)} bytes, shorter than the {_STL_HEADER}-byte STL header")
    (count,) = struct.unpack_from("<I", data, 80)
    expected = _STL_HEADER + count * _STL_TRIANGLE.itemsize
    if len(data) != expected or count == 0:
        raise MeshError(f"{path}: header says {count} triangles ({expected} bytes), file has {len(data)} bytes "
                        "(an ASCII STL, or truncated)")
    triangles = np.frombuffer(data, dtype=_STL_TRIANGLE, count=count, offset=_STL_HEADER)
    vertices = triangles["vertices"].reshape(-1, 3).astype(float)
    if not np.all(np.isfinite(vertices)):
        raise MeshError(f"{path}: non-finite vertex coordinates")
    return vertices


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split()]


def collision_meshes(urdf_text: str) -> dict[str, Path]:
    """Link name → collision mesh file, for links whose only collision is an unscaled mesh at the link frame."""
    meshes: dict[str, Path] = {}
    for link in ElementTree.fromstring(urdf_text).iter("link"):
        collisions = link.findall("collision")
        if len(collisions) != 1 or (mesh := collisions[0].find("geometry/mesh")) is None:
            continue
        origin = collisions[0].find("origin")
        pose = "0 0 0 0 0 0" if origin is None else origin.get("xyz", "0 0 0") + " " + origin.get("rpy", "0 0 0")
        at_link_frame = not any(_floats(pose))
        if at_link_frame and _floats(mesh.get("scale", "1 1 1")) == [1.0, 1.0, 1.0]:
            meshes[link.attrib["name"]] = Path(mesh.attrib["filename"])
    return meshes


def hull_planes(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convex hull of ``vertices`` [m] as facets A x + b ≤ 0: unit outward normals A (F, 3), offsets b (F,) [m]."""
    equations = ConvexHull(vertices).equations
    return equations[:, :3].copy(), equations[:, 3].copy()


def link_hulls(links: set[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Hull facets of each link's collision mesh in the robot description; MeshError for a link without one."""
    meshes = collision_meshes(robot_urdf_text(ToolSpec()))
    missing = sorted(links - set(meshes))
    if missing:
        raise MeshError(f"links {missing} have no single unscaled collision mesh at the link frame to place taxels on")
    return {link: hull_planes(read_binary_stl(meshes[link])) for link in sorted(links)}


# --- placement --------------------------------------------------------------------------------
def angular_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(e₁, e₂): e₁ the link axis least aligned with the unit ``axis``, orthogonalised; e₂ = axis × e₁."""
    first = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e1 = first - (first @ axis) * axis
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _angles(patch: Patch) -> np.ndarray:
    """θ_j [rad]: centres of per_ring equal slices of the arc."""
    return patch.angle + patch.arc * ((np.arange(patch.per_ring) + 0.5) / patch.per_ring - 0.5)


def _directions(patch: Patch) -> np.ndarray:
    """Unit directions (per_ring, 3) of the angles θ_j in the plane normal to the axis."""
    e1, e2 = angular_basis(patch.axis)
    angles = _angles(patch)
    return np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2


def _ring_rays(patch: Patch) -> tuple[np.ndarray, np.ndarray]:
    """Axis points and radial directions (rings·per_ring, 3) of a cylinder or hull patch, ring by ring."""
    offsets = ((np.arange(patch.rings) + 0.5) / patch.rings - 0.5) * patch.length
    axis_points = patch.center + offsets[:, None] * patch.axis
    directions = _directions(patch)
    origins = np.repeat(axis_points, patch.per_ring, axis=0)
    return origins, np.tile(directions, (patch.rings, 1))


def cylinder_taxels(patch: Patch) -> tuple[np.ndarray, np.ndarray]:
    """Positions [m] and normals on the side of the patch's cylinder."""
    origins, directions = _ring_rays(patch)
    return origins + patch.radius * directions, directions


def hull_taxels(patch: Patch, planes: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Positions [m] and normals where the patch's radial rays leave the hull A x + b ≤ 0.

    Along o + t d the facet f is crossed at t_f = −(A_f·o + b_f)/(A_f·d) for A_f·d > 0; the ray
    leaves at the smallest t_f, with that facet's normal.
    """
    normals, offsets = planes
    origins, directions = _ring_rays(patch)
    depth = -(origins @ normals.T + offsets)  # (K, F) distance of each origin inside each facet plane
    outside = np.flatnonzero(depth.min(axis=1) < _INSIDE_MARGIN)
    if outside.size:
        k = int(outside[0])
        raise PatchError(f"patch {patch.name!r}: ring {k // patch.per_ring} axis point "
                         f"{np.round(origins[k], 4).tolist()} is not inside the collision hull of {patch.link}")
    approach = directions @ normals.T
    with np.errstate(divide="ignore"):
        exits = np.where(approach > 1e-12, depth / approach, np.inf)
    facet = np.argmin(exits, axis=1)
    rows = np.arange(len(origins))
    return origins + exits[rows, facet][:, None] * directions, normals[facet]


def disc_taxels(patch: Patch) -> tuple[np.ndarray, np.ndarray]:
    """Positions [m] and normals (all = axis) of the centre and the rings of a disc patch."""
    radii = patch.radius * np.arange(1, patch.rings + 1) / patch.rings
    rings = patch.center + (radii[:, None, None] * _directions(patch)[None]).reshape(-1, 3)
    positions = np.vstack([patch.center, rings])
    return positions, np.tile(patch.axis, (len(positions), 1))


def place_patch(patch: Patch, hulls: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Positions [m] (count, 3) and unit outward normals (count, 3) of a patch's taxels, link frame."""
    if patch.shape == "cylinder":
        return cylinder_taxels(patch)
    if patch.shape == "hull":
        if patch.link not in hulls:
            raise MeshError(f"patch {patch.name!r}: no collision hull of {patch.link} to place its taxels on")
        return hull_taxels(patch, hulls[patch.link])
    return disc_taxels(patch)


def generate_layout(patches: tuple[Patch, ...], hulls: dict[str, tuple[np.ndarray, np.ndarray]]) -> SkinLayout:
    """The layout of ``patches`` in their order; ``hulls`` holds the facets of every hull patch's link."""
    placed = [place_patch(patch, hulls) for patch in patches]
    return SkinLayout(
        ids=np.concatenate([p.block * IDS_PER_BLOCK + np.arange(p.count, dtype=np.uint32) for p in patches]),
        links=tuple(patch.link for patch in patches for _ in range(patch.count)),
        positions=np.vstack([positions for positions, _ in placed]),
        normals=np.vstack([normals for _, normals in placed]),
        proximity_range=np.concatenate([np.full(patch.count, patch.proximity_range) for patch in patches]),
        force_range=np.concatenate([np.full(patch.count, patch.force_range) for patch in patches]),
    )


def layout_from_patches(path: Path) -> SkinLayout:
    """Load a patch file and place its taxels on the robot description's surfaces."""
    patches = load_patches(path)
    return generate_layout(patches, link_hulls({patch.link for patch in patches if patch.shape == "hull"}))
