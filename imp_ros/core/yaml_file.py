"""Reading the project's YAML files (scenarios, skin layout, calibration, patches) with named errors.

Each file kind has its own error type (ScenarioError, LayoutError, ...); ``read_yaml`` raises that
type for a file that cannot be read, is not UTF-8 or is not YAML, naming the file, and
``parse_file`` adds the file's name to the errors of the kind's parser. The value checks
(``finite_number``, ``integer_in``, ``vector3``) raise the caller's error type, naming the field.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # the C loader when PyYAML has it: 10× faster
T = TypeVar("T")


def taxel_file_text(header: str, rows: Iterable[str]) -> str:
    """The text of a per-taxel file (layout, calibration): ``header`` lines as comments, then
    ``taxels:`` with one flow-style mapping per row (each row the mapping's text, without braces)."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()] + ["taxels:"]
    lines += [f"  - {{{row}}}" for row in rows]
    return "\n".join(lines) + "\n"


def read_yaml(path: Path, error: type[ValueError], what: str) -> Any:
    """The YAML document in ``path``; ``error`` naming the file (and ``what`` it should hold, e.g. "the skin
    layout") otherwise."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as failure:
        raise error(f"{path}: cannot read {what}: {failure.strerror}") from None
    except UnicodeDecodeError as failure:
        raise error(f"{path}: not UTF-8 text: {failure.reason} at byte {failure.start}") from None
    try:
        return yaml.load(text, Loader=_LOADER)
    except (yaml.YAMLError, ValueError) as failure:  # ValueError: an int literal of more than 4300 digits
        raise error(f"{path}: not valid YAML: {failure}") from None


def parse_file(path: Path, error: type[ValueError], what: str, parse: Callable[[Any], T]) -> T:
    """``parse`` of the YAML document in ``path``; its ``error`` is re-raised with the file's name in front."""
    raw = read_yaml(path, error, what)
    try:
        return parse(raw)
    except error as failure:
        raise error(f"{path}: {failure}") from None


def finite_number(value: Any, where: str, error: type[ValueError], positive: bool = False) -> float:
    """``value`` as a float, else ``error`` naming ``where``: not a number, not finite, or (``positive``) ≤ 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"{where}: expected a finite number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:  # an int beyond the float range
        raise error(f"{where}: expected a finite number, got an integer of {value.bit_length()} bits") from None
    if not math.isfinite(number):
        raise error(f"{where}: expected a finite number, got {value!r}")
    if positive and number <= 0.0:
        raise error(f"{where}: must be > 0, got {value!r}")
    return number


def integer_in(value: Any, where: str, low: int, high: int, error: type[ValueError]) -> int:
    """``value`` if it is an integer in [low, high], else ``error`` naming ``where``."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise error(f"{where}: expected an integer in [{low}, {high}], got {value!r}")
    return value


def vector3(value: Any, where: str, error: type[ValueError]) -> np.ndarray:
    """``value`` (a list [x, y, z] of finite numbers) as a (3,) array, else ``error`` naming ``where``."""
    if not isinstance(value, list) or len(value) != 3:
        raise error(f"{where}: expected a list of three numbers [x, y, z], got {value!r}")
    return np.array([finite_number(v, f"{where}[{axis}]", error) for axis, v in zip("xyz", value)])
