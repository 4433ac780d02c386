"""Motion-control continuity (paper IV, Fig. 6): the initial contact force with a fixed rigid cylinder
at cruising speeds from 0.01 to 0.07 m/s, in the in-process loop (``sim.closed_loop``).

The scenario is ``fixed_on_line`` (a post on the straight line to the target). The cruising speed
v = k_g r_p / k_d (``fields.cruise_speed``) is set through the attraction gain k_g = v k_d / r_p;
every other parameter is the default. The initial contact force is the summary's
(``evaluation.summary.contact_episodes``): the largest true robot–post force within 50 ms of the
first touch, from the fake hardware's contact forces at each planner tick. The paper reports
1.0 ± 0.7 N over this range; the target here is below 1.0 N at every speed.

    python -m imp_ros.sim.continuity_sweep [--out docs/continuity.png]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from imp_ros.core.scenario import load_scenario
from imp_ros.evaluation.summary import contact_episodes
from imp_ros.paths import scenario_path
from imp_ros.sim.closed_loop import LoopParams, LoopTrace, run_closed_loop
from imp_ros.sim.probing import default_setup

SPEEDS = (0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07)  # m/s
SCENARIO = "fixed_on_line"


def initial_contact(trace: LoopTrace) -> tuple[float, float]:
    """(initial contact force [N], tool speed [m/s] at the touch) of the trace's first contact episode; NaN if none."""
    episodes = contact_episodes(trace.times, trace.object_forces.max(axis=1))
    if not episodes:
        return float("nan"), float("nan")
    first = int(np.searchsorted(trace.times, episodes[0].start_s))
    before = trace.speed[max(0, first - 5):first + 1]
    return episodes[0].initial_force_n, float(before.max())


def sweep(speeds: tuple[float, ...] = SPEEDS) -> list[dict[str, float]]:
    """Per cruising speed: the speed [m/s], the peak speed reached [m/s], the speed at the touch [m/s]
    and the initial contact force [N]. Each run lasts until 3 s after the tool, at that speed, would
    have covered the 9 cm to the post."""
    setup = default_setup()
    scenario = load_scenario(scenario_path(SCENARIO), setup.config.reach)
    rows = []
    for speed in speeds:
        params = LoopParams()
        planner = params.planner
        gain = speed * planner.viscous_gain / planner.energy_radius
        params = replace(params, planner=replace(planner, attraction_gain=gain))
        trace = run_closed_loop(scenario, params, time_limit=0.09 / speed + 3.0, setup=setup)
        force, touch_speed = initial_contact(trace)
        rows.append({"cruise_mps": speed, "peak_speed_mps": float(trace.speed.max()), "touch_speed_mps": touch_speed,
                     "initial_force_n": force})
    return rows


def plot(rows: list[dict[str, float]], path: Path) -> None:
    """Initial contact force against cruising speed, with the paper's 1.0 ± 0.7 N band."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = np.array([r["cruise_mps"] for r in rows])
    forces = np.array([r["initial_force_n"] for r in rows])
    figure, axes = plt.subplots(figsize=(6, 4))
    axes.fill_between([speeds.min(), speeds.max()], 0.3, 1.7, color="0.85", label="paper: 1.0 ± 0.7 N")
    axes.axhline(1.0, color="tab:red", linestyle="--", label="target: < 1.0 N")
    axes.plot(speeds, forces, "o-", label="imp_ros (fixed post, in-process loop)")
    axes.set_xlabel("cruising speed [m/s]")
    axes.set_ylabel("initial contact force [N]")
    axes.set_ylim(bottom=0.0)
    axes.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("continuity.png"), help="plot file")
    args = parser.parse_args(argv)
    rows = sweep()
    print("| cruising speed [m/s] | peak speed [m/s] | speed at the touch [m/s] | initial contact force [N] |")
    print("| --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['cruise_mps']:.2f} | {r['peak_speed_mps']:.3f} | {r['touch_speed_mps']:.4f} | {r['initial_force_n']:.2f} |")
    plot(rows, args.out)
    print(f"plot: {args.out}")


if __name__ == "__main__":
    main()
