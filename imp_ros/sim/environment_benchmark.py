"""The understanding node's model cost per reading (``EnvironmentModel.update``), on skin readings from the simulator.

Readings: an elastic cylinder probed for ``duration`` s (``sim.probing.probe_readings``, through the
bridge core) with three neighbours 4–7 cm beside the push line, in the probe's proximity range: the
tracker discovers four objects, refits the ones it sees while the probe presses, and the contact
pairs go into the probed one's model. The readings are made first, then the model's two paths
are timed (wall clock, one core) as the node calls them: the contact path per reading, the
tracker per ``object_period`` of points.
"""

from __future__ import annotations

import time

import numpy as np

from imp_ros.core.scenario import ObjectSpec, Table
from imp_ros.core.skin.taxel_stream import StreamParams, TaxelStream
from imp_ros.core.understanding.environment import EnvironmentModel, EnvironmentParams, ObjectBatch
from imp_ros.sim.probing import ProbeParams, default_setup, probe_readings

PROBED = ObjectSpec(name="probed", x=0.50, y=0.0, kind="elastic", radius=0.04, height=0.10, mass=0.2,
                    friction=0.1, stiffness=400.0, damping=10.0)
NEIGHBOURS = (ObjectSpec(name="left", x=0.44, y=0.11, kind="fixed", radius=0.035, height=0.10),
              ObjectSpec(name="right", x=0.45, y=-0.12, kind="movable", radius=0.05, height=0.10),
              ObjectSpec(name="behind_left", x=0.58, y=0.10, kind="fixed", radius=0.03, height=0.10))
APPROACH = 0.06  # m from the probed object at the start: its face is seen over a wide arc on the way in


def percentiles(name: str, durations: list[float]) -> dict[str, float]:
    """``<name>_us_median``, ``_p99`` and ``_max`` of durations [s], in µs."""
    micro = np.array(durations) * 1e6
    return {f"{name}_us_{label}": float(np.percentile(micro, q)) for label, q in (("median", 50), ("p99", 99), ("max", 100))}


def bench_environment(duration: float = 8.0, seed: int = 0) -> dict[str, float]:
    """µs per reading on the contact path (surface points + ``update_contact``, the node's callback)
    and per tracker update (``update_objects`` on ``object_period`` s of points, the node's worker
    thread), median, p99 and max; readings, tracks found, pairs and whether the probed object came
    out elastic."""
    setup = default_setup()
    stream = TaxelStream(setup.layout, setup.calibration, setup.robot, StreamParams(transport_latency=0.0))
    samples = list(probe_readings(PROBED, duration, seed, ProbeParams(gap=APPROACH), setup, stream, NEIGHBOURS))
    params = EnvironmentParams(table_height=Table().height)
    model = EnvironmentModel(setup.robot, setup.layout, params)
    batches, reading_costs, object_costs = ObjectBatch(params.object_period), [], []
    for sample in samples:
        start = time.perf_counter()
        points, disc = model.surface(sample.reading, sample.joint_positions)
        model.update_contact(sample.reading, sample.joint_positions, sample.joint_velocities)
        reading_costs.append(time.perf_counter() - start)
        batch = batches.add(sample.reading.stamp, points, disc)
        if batch is not None:
            start = time.perf_counter()
            model.update_objects(*batch)
            object_costs.append(time.perf_counter() - start)
    labels = [m.label for m in model.models.values()]
    return {"readings": float(len(samples)), "tracks": float(len(model.tracks())),
            "pairs": float(model.counters.pairs), "models": float(len(labels)),
            "probed_elastic": float(labels == ["elastic"]),
            **percentiles("reading", reading_costs), **percentiles("objects", object_costs),
            "objects_updates_per_s": len(object_costs) / duration,
            "cpu_share_pct": 100.0 * (sum(reading_costs) + sum(object_costs)) / duration}


if __name__ == "__main__":
    for key, value in bench_environment().items():
        print(f"{key}: {value:.1f}")
