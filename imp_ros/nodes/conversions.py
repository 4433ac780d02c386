"""Message ↔ numpy conversions shared by the nodes (thin, no algorithm)."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

CLASS_COLOURS = {"unknown": (0.6, 0.6, 0.6), "operable": (0.2, 0.7, 0.2), "inoperable": (0.8, 0.2, 0.2)}  # RViz, RGB


def to_time_msg(seconds: float) -> Time:
    """Seconds → builtin_interfaces/Time (rounded to the nanosecond)."""
    nanoseconds = int(round(seconds * 1e9))
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def to_seconds(stamp: Time) -> float:
    """builtin_interfaces/Time → seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def vector_or_none(values: object, size: int) -> np.ndarray | None:
    """A finite float vector of ``size`` entries, or None when the field is short, long or not finite."""
    array = np.asarray(values, dtype=float)
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        return None
    return array


def diagnostics(stamp: Time, name: str, level: bytes, message: str, values: dict[str, object]) -> DiagnosticArray:
    """One DiagnosticArray with a single status of ``name`` and its key/value pairs."""
    status = DiagnosticStatus(
        level=level,
        name=name,
        message=message,
        hardware_id="imp_ros",
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
    )
    return DiagnosticArray(header=Header(stamp=stamp, frame_id=""), status=[status])
