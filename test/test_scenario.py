"""Scenario files: the shipped ones validate, every malformed one is refused with a message that
names the problem and the file (imp_ros.core.scenario)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
import yaml

from imp_ros import paths
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import ScenarioError, load_scenario, parse_scenario

SCENARIO_DIR = paths.repo_root() / "config" / "scenarios"
REACH = load_robot_config().reach
TARGETS = [[0.60, 0.10]]  # m, a valid target: on the table, 0.61 m from the base axis


def movable(**changes: object) -> dict[str, object]:
    """A valid movable cylinder c1 at (0.50, 0.10) m, with ``changes`` applied."""
    spec: dict[str, object] = {"name": "c1", "kind": "movable", "x": 0.50, "y": 0.10}
    spec.update(changes)
    return spec


def load_raw(tmp_path: Path, raw: object, name: str = "case.yaml") -> Path:
    """Write ``raw`` as a YAML file in ``tmp_path``; return its path."""
    path = tmp_path / name
    path.write_text(yaml.safe_dump(raw))
    return path


def refusal(path: Path) -> str:
    """The message of the ScenarioError raised by loading ``path`` (fails the test if none is raised)."""
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path, REACH)
    message = str(caught.value)
    assert str(path) in message, f"the message does not name the file: {message}"
    return message


# --- the shipped scenarios --------------------------------------------------------------------


def shipped_files() -> list[Path]:
    return sorted(SCENARIO_DIR.glob("*.yaml"))


def test_default_and_three_objects_are_shipped():
    names = {p.stem for p in shipped_files()}
    assert {"default", "three_objects"} <= names


@pytest.mark.parametrize("path", shipped_files(), ids=lambda p: p.name)
def test_shipped_scenario_validates(path: Path):
    scenario = load_scenario(path, REACH)
    assert scenario.targets, "a scenario needs targets"
    assert scenario.source == str(path)


@pytest.mark.parametrize("path", shipped_files(), ids=lambda p: p.name)
def test_shipped_scenario_starts_with_a_comment_saying_what_it_is(path: Path):
    first = path.read_text().splitlines()[0]
    assert first.startswith("# ") and len(first) > 20, first


def test_default_scenario_is_an_empty_table_with_three_spaced_targets():
    scenario = load_scenario(SCENARIO_DIR / "default.yaml", REACH)
    assert scenario.objects == ()
    assert len(scenario.targets) == 3
    assert scenario.target_tolerance == 0.005
    assert scenario.time_limit == 90.0
    home = load_robot_config().home_xy
    legs = [home, *scenario.targets]
    for a, b in zip(legs, legs[1:]):
        assert 0.2 <= math.dist(a, b) <= 0.3, f"leg {a} -> {b} is {math.dist(a, b):.3f} m"


def test_three_objects_scenario_has_one_object_of_each_kind():
    scenario = load_scenario(SCENARIO_DIR / "three_objects.yaml", REACH)
    kinds = {o.name: o.kind for o in scenario.objects}
    assert kinds == {"c1": "movable", "e1": "elastic", "f1": "fixed"}
    elastic = next(o for o in scenario.objects if o.kind == "elastic")
    assert (elastic.stiffness, elastic.damping) == (400.0, 8.0)
    fixed = next(o for o in scenario.objects if o.kind == "fixed")
    assert fixed.radius == 0.06
    assert scenario.targets == ((0.70, 0.20), (0.45, -0.25))


def test_minimal_scenario_gets_the_documented_defaults():
    scenario = parse_scenario({"targets": TARGETS, "objects": [movable()]}, REACH, source="mini.yaml")
    assert scenario.table.center == (0.6, 0.0)
    assert scenario.table.size == (1.2, 0.9)
    assert scenario.table.height == 0.0
    assert scenario.target_tolerance == 0.005
    assert scenario.time_limit == 90.0
    assert scenario.name == "mini"
    obj = scenario.objects[0]
    assert (obj.radius, obj.height, obj.mass, obj.friction) == (0.05, 0.20, 0.5, 0.5)
    assert obj.stiffness is None and obj.damping is None


# --- malformed scenarios ----------------------------------------------------------------------

BAD_SCENARIOS = {
    # case: (raw mapping, fragments the message must contain)
    "unknown_top_level_key": ({"targets": TARGETS, "colour": "red"}, ["unknown key", "colour"]),
    "unknown_table_key": ({"targets": TARGETS, "table": {"centre": [0.6, 0.0]}}, ["table", "unknown key", "centre"]),
    "unknown_object_key": ({"targets": TARGETS, "objects": [movable(colour="red")]}, ["objects[0]", "colour"]),
    "string_for_x": ({"targets": TARGETS, "objects": [movable(x="0.5")]}, ["(c1).x", "expected a finite number"]),
    "bool_for_radius": ({"targets": TARGETS, "objects": [movable(radius=True)]}, ["(c1).radius", "True"]),
    "bool_in_target": ({"targets": [[True, 0.1]]}, ["targets[0][0]", "expected a finite number"]),
    "nan_for_y": ({"targets": TARGETS, "objects": [movable(y=math.nan)]}, ["(c1).y", "nan"]),
    "inf_in_target": ({"targets": [[0.6, math.inf]]}, ["targets[0][1]", "expected a finite number"]),
    "three_coordinates_target": ({"targets": [[0.6, 0.1, 0.0]]}, ["targets[0]", "two numbers"]),
    "negative_radius": ({"targets": TARGETS, "objects": [movable(radius=-0.05)]}, ["(c1).radius", "> 0"]),
    "zero_tolerance": ({"targets": TARGETS, "target_tolerance": 0}, ["target_tolerance", "> 0"]),
    "negative_friction": ({"targets": TARGETS, "objects": [movable(friction=-0.1)]}, ["(c1).friction", ">= 0"]),
    "missing_kind": ({"targets": TARGETS, "objects": [{"name": "c1", "x": 0.5, "y": 0.1}]}, ["objects[0]", "'kind'"]),
    "object_off_the_table": ({"targets": TARGETS, "objects": [movable(x=1.18)]}, ["'c1'", "off the table"]),
    "objects_overlap": (
        {"targets": TARGETS, "objects": [movable(), movable(name="c2", x=0.58)]},
        ["'c1'", "'c2'", "overlap by 0.020 m"],
    ),
    "target_too_far": ({"targets": [[0.90, 0.0]]}, ["targets[0]", "out of reach", "0.900 m"]),
    "target_too_close": ({"targets": [[0.15, 0.05]]}, ["targets[0]", "out of reach", "0.158 m"]),
    "target_off_the_table": ({"targets": [[0.5, 0.5]]}, ["targets[0]", "off the table"]),
    "second_target_off_the_table": ({"targets": [[0.6, 0.1], [0.6, -0.46]]}, ["targets[1]", "off the table"]),
    "target_inside_fixed_object": (
        {"targets": [[0.52, 0.1]], "objects": [movable(kind="fixed")]},
        ["targets[0]", "inside the fixed object 'c1'"],
    ),
    "elastic_without_stiffness": (
        {"targets": TARGETS, "objects": [movable(kind="elastic", damping=8)]},
        ["(c1)", "elastic", "stiffness"],
    ),
    "elastic_without_damping": (
        {"targets": TARGETS, "objects": [movable(kind="elastic", stiffness=400)]},
        ["(c1)", "elastic", "damping"],
    ),
    "stiffness_on_movable": (
        {"targets": TARGETS, "objects": [movable(stiffness=400)]},
        ["(c1)", "stiffness", "only apply to elastic", "movable"],
    ),
    "damping_on_fixed": (
        {"targets": [[0.7, 0.1]], "objects": [movable(kind="fixed", damping=8)]},
        ["(c1)", "damping", "fixed"],
    ),
    "unknown_kind": ({"targets": TARGETS, "objects": [movable(kind="rubber")]}, ["(c1).kind", "rubber"]),
    "duplicate_names": (
        {"targets": TARGETS, "objects": [movable(), movable(y=-0.2)]},
        ["duplicate name 'c1'"],
    ),
    "empty_targets": ({"targets": []}, ["targets", "non-empty list"]),
    "missing_targets": ({"objects": []}, ["targets", "non-empty list"]),
    "not_a_mapping": ([[0.6, 0.1]], ["expected a mapping", "list"]),
    "objects_not_a_list": ({"targets": TARGETS, "objects": {"c1": movable()}}, ["objects", "expected a list"]),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENARIOS))
def test_bad_scenario_is_refused_naming_the_problem_and_the_file(tmp_path: Path, case: str):
    raw, fragments = BAD_SCENARIOS[case]
    message = refusal(load_raw(tmp_path, raw, f"{case}.yaml"))
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} missing from: {message}"


def test_every_bad_case_is_valid_once_the_problem_is_removed():
    """The bad cases differ from a valid scenario by one fault only (so each tests what it says)."""
    base = {"targets": TARGETS, "objects": [movable()]}
    parse_scenario(base, REACH)
    parse_scenario({"targets": TARGETS, "objects": [movable(), movable(name="c2", x=0.62)]}, REACH)  # touching is fine
    parse_scenario({"targets": [[0.56, 0.1]], "objects": [movable(kind="fixed")]}, REACH)  # beside the fixed one
    parse_scenario({"targets": [[0.52, 0.1]], "objects": [movable()]}, REACH)  # inside a movable one is allowed
    parse_scenario({"targets": [[0.79, 0.0], [0.26, 0.0]]}, REACH)  # both annulus edges
    parse_scenario({"targets": TARGETS, "objects": [movable(kind="elastic", stiffness=400, damping=8)]}, REACH)


def test_parse_scenario_names_its_source():
    with pytest.raises(ScenarioError, match=r"^from-the-node: targets\[0\]"):
        parse_scenario({"targets": [[0.9, 0.0]]}, REACH, source="from-the-node")


def test_empty_file_is_refused_as_not_a_mapping(tmp_path: Path):
    path = tmp_path / "empty.yaml"
    path.write_text("")
    assert "expected a mapping" in refusal(path)


def test_invalid_yaml_file_is_refused(tmp_path: Path):
    path = tmp_path / "broken.yaml"
    path.write_text("targets: [[0.6, 0.1]\n")
    assert "not valid YAML" in refusal(path)


def test_missing_file_is_refused(tmp_path: Path):
    assert "cannot read scenario" in refusal(tmp_path / "no_such_scenario.yaml")


def test_directory_instead_of_file_is_refused(tmp_path: Path):
    assert "cannot read scenario" in refusal(tmp_path)


# Robustness: every malformed input must give a ScenarioError, never another exception type.


@pytest.mark.parametrize("digits", [400, 5000], ids=["beyond_float_range", "beyond_int_parse_limit"])
def test_huge_integer_coordinate_is_refused_as_scenario_error(tmp_path: Path, digits: int):
    """400 digits overflow float(); over 4300 digits Python refuses to parse the int at all."""
    path = tmp_path / "huge.yaml"
    path.write_text("targets:\n  - [1" + "0" * digits + ", 0.0]\n")
    refusal(path)


def test_file_that_is_not_utf8_text_is_refused_as_scenario_error(tmp_path: Path):
    path = tmp_path / "binary.yaml"
    path.write_bytes(b"\xff\xfe\xfa targets: [[0.6, 0.1]]\n")
    refusal(path)


# --- the documentation matches the schema -----------------------------------------------------

DOC = paths.repo_root() / "docs" / "scenarios.md"


def test_the_docs_schema_tables_list_exactly_the_schema_keys():
    from imp_ros.core.scenario import _OBJECT_KEYS, _TABLE_KEYS, _TOP_KEYS

    text = DOC.read_text(encoding="utf-8")
    schema = text[text.index("## Schema") : text.index("## Validation rules")]
    first_cells = [line.split("|")[1] for line in schema.splitlines() if line.startswith("| `")]
    documented = {name for cell in first_cells for name in re.findall(r"`([a-z_]+)`", cell)}
    keys = _TOP_KEYS | _TABLE_KEYS | _OBJECT_KEYS
    assert keys - documented == set(), "schema keys without a row in the docs"
    assert documented - keys == set(), "documented keys the schema does not know"


def test_yaml_example_in_the_docs_validates():
    text = DOC.read_text(encoding="utf-8")
    examples = [block.split("```")[0] for block in text.split("```yaml\n")[1:]]
    assert examples, "the docs hold a YAML example"
    for example in examples:
        parse_scenario(yaml.safe_load(example), REACH, source=f"{DOC.name} example")
