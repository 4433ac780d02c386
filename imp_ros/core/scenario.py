"""Scenario files: the table, the objects on it and the targets, validated with clear errors.

The world frame has its origin at the robot base, x forward, z up (REP 103). Every length is in m,
mass in kg, stiffness K in N/m, damping D in N·s/m, time in s. The schema is documented in
``docs/scenarios.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from imp_ros.core.yaml_file import finite_number, read_yaml


OBJECT_KINDS = ("fixed", "movable", "elastic")
DEFAULT_RADIUS = 0.05
DEFAULT_HEIGHT = 0.20
DEFAULT_MASS = 0.5
DEFAULT_FRICTION = 0.5


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message names the file and the offending key."""


@dataclass(frozen=True)
class Table:
    """Table-top rectangle: centre [m] (x, y), size [m] (along x, along y), top height [m]."""

    center: tuple[float, float] = (0.6, 0.0)
    size: tuple[float, float] = (1.2, 0.9)
    height: float = 0.0

    def contains_disc(self, x: float, y: float, radius: float) -> bool:
        """Whether a disc of ``radius`` at (x, y) lies wholly on the table top."""
        half_x, half_y = self.size[0] / 2.0, self.size[1] / 2.0
        return abs(x - self.center[0]) + radius <= half_x and abs(y - self.center[1]) + radius <= half_y


@dataclass(frozen=True)
class ObjectSpec:
    """One cylinder standing on the table."""

    name: str
    x: float
    y: float
    kind: str
    radius: float = DEFAULT_RADIUS
    height: float = DEFAULT_HEIGHT
    mass: float = DEFAULT_MASS
    friction: float = DEFAULT_FRICTION
    stiffness: float | None = None  # N/m, elastic only
    damping: float | None = None  # N·s/m, elastic only


@dataclass(frozen=True)
class Reach:
    """Annulus about the base axis [m] where the tool can work pointing down."""

    min_radius: float
    max_radius: float

    def contains(self, x: float, y: float) -> bool:
        """Whether the horizontal point (x, y) [m] is inside the annulus."""
        return self.min_radius <= math.hypot(x, y) <= self.max_radius


@dataclass(frozen=True)
class Scenario:
    """A validated scenario."""

    table: Table
    objects: tuple[ObjectSpec, ...]
    targets: tuple[tuple[float, float], ...]
    target_tolerance: float = 0.005
    time_limit: float = 90.0
    name: str = "scenario"
    source: str = field(default="", compare=False)


_TOP_KEYS = {"table", "objects", "targets", "target_tolerance", "time_limit", "name", "description"}
_TABLE_KEYS = {"center", "size", "height"}
_OBJECT_KEYS = {"name", "x", "y", "kind", "radius", "height", "mass", "friction", "stiffness", "damping"}


def _number(value: Any, where: str, positive: bool = False) -> float:
    return finite_number(value, where, ScenarioError, positive)


def _pair(value: Any, where: str, positive: bool = False) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ScenarioError(f"{where}: expected a list of two numbers [x, y], got {value!r}")
    return (_number(value[0], f"{where}[0]", positive), _number(value[1], f"{where}[1]", positive))


def _mapping(value: Any, where: str, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}: expected a mapping, got {type(value).__name__}")
    unknown = sorted(set(map(str, value)) - allowed)
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    return value


def _parse_table(raw: Any) -> Table:
    data = _mapping(raw, "table", _TABLE_KEYS)
    return Table(
        center=_pair(data.get("center", Table.center), "table.center"),
        size=_pair(data.get("size", Table.size), "table.size", positive=True),
        height=_number(data.get("height", Table.height), "table.height"),
    )


def _parse_object(raw: Any, index: int) -> ObjectSpec:
    where = f"objects[{index}]"
    data = _mapping(raw, where, _OBJECT_KEYS)
    for key in ("name", "x", "y", "kind"):
        if key not in data:
            raise ScenarioError(f"{where}: missing key {key!r}")
    name = data["name"]
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{where}.name: expected a non-empty string, got {name!r}")
    where = f"objects[{index}] ({name})"
    kind = data["kind"]
    if kind not in OBJECT_KINDS:
        raise ScenarioError(f"{where}.kind: expected one of {list(OBJECT_KINDS)}, got {kind!r}")
    elastic_keys = {"stiffness", "damping"} & set(data)
    if kind == "elastic" and elastic_keys != {"stiffness", "damping"}:
        raise ScenarioError(f"{where}: an elastic object needs both 'stiffness' [N/m] and 'damping' [N·s/m]")
    if kind != "elastic" and elastic_keys:
        raise ScenarioError(f"{where}: {sorted(elastic_keys)} only apply to elastic objects, not {kind!r}")
    friction = _number(data.get("friction", DEFAULT_FRICTION), f"{where}.friction")
    if friction < 0:
        raise ScenarioError(f"{where}.friction: must be >= 0, got {friction}")
    return ObjectSpec(
        name=name,
        x=_number(data["x"], f"{where}.x"),
        y=_number(data["y"], f"{where}.y"),
        kind=kind,
        radius=_number(data.get("radius", DEFAULT_RADIUS), f"{where}.radius", positive=True),
        height=_number(data.get("height", DEFAULT_HEIGHT), f"{where}.height", positive=True),
        mass=_number(data.get("mass", DEFAULT_MASS), f"{where}.mass", positive=True),
        friction=friction,
        stiffness=_number(data["stiffness"], f"{where}.stiffness", positive=True) if kind == "elastic" else None,
        damping=_number(data["damping"], f"{where}.damping", positive=True) if kind == "elastic" else None,
    )


def _check_layout(scenario: Scenario, reach: Reach) -> None:
    """Geometric checks: objects on the table and apart, targets on the table, reachable, free of fixed objects."""
    table = scenario.table
    names: set[str] = set()
    for obj in scenario.objects:
        if obj.name in names:
            raise ScenarioError(f"objects: duplicate name {obj.name!r}")
        names.add(obj.name)
        if not table.contains_disc(obj.x, obj.y, obj.radius):
            raise ScenarioError(f"object {obj.name!r} at ({obj.x}, {obj.y}) with radius {obj.radius} is off the table")
    for i, a in enumerate(scenario.objects):
        for b in scenario.objects[i + 1 :]:
            gap = math.hypot(a.x - b.x, a.y - b.y) - a.radius - b.radius
            if gap < 0:
                raise ScenarioError(f"objects {a.name!r} and {b.name!r} overlap by {-gap:.3f} m")
    for i, (x, y) in enumerate(scenario.targets):
        if not table.contains_disc(x, y, 0.0):
            raise ScenarioError(f"targets[{i}] ({x}, {y}) is off the table")
        if not reach.contains(x, y):
            raise ScenarioError(
                f"targets[{i}] ({x}, {y}) is out of reach: {math.hypot(x, y):.3f} m from the base axis, "
                f"the tool works between {reach.min_radius} and {reach.max_radius} m"
            )
        for obj in scenario.objects:
            if obj.kind == "fixed" and math.hypot(x - obj.x, y - obj.y) < obj.radius:
                raise ScenarioError(f"targets[{i}] ({x}, {y}) lies inside the fixed object {obj.name!r}")


def parse_scenario(raw: Any, reach: Reach, source: str = "<scenario>") -> Scenario:
    """Validate a scenario mapping (as loaded from YAML); raise ScenarioError naming ``source``."""
    try:
        data = _mapping(raw, "scenario", _TOP_KEYS)
        objects_raw = data.get("objects") or []
        if not isinstance(objects_raw, list):
            raise ScenarioError(f"objects: expected a list, got {type(objects_raw).__name__}")
        targets_raw = data.get("targets")
        if not isinstance(targets_raw, list) or not targets_raw:
            raise ScenarioError("targets: expected a non-empty list of [x, y] points")
        scenario = Scenario(
            table=_parse_table(data.get("table", {})),
            objects=tuple(_parse_object(o, i) for i, o in enumerate(objects_raw)),
            targets=tuple(_pair(t, f"targets[{i}]") for i, t in enumerate(targets_raw)),
            target_tolerance=_number(data.get("target_tolerance", 0.005), "target_tolerance", positive=True),
            time_limit=_number(data.get("time_limit", 90.0), "time_limit", positive=True),
            name=str(data.get("name", Path(source).stem)),
            source=source,
        )
        _check_layout(scenario, reach)
    except ScenarioError as error:
        raise ScenarioError(f"{source}: {error}") from None
    return scenario


def load_scenario(path: Path, reach: Reach) -> Scenario:
    """Read and validate a scenario YAML file."""
    return parse_scenario(read_yaml(path, ScenarioError, "scenario"), reach, source=str(path))
