"""The run plot: tool path over the table and objects, and tool speed over time (PNG, headless)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (backend first)
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from imp_ros.core.scenario import Scenario  # noqa: E402
from imp_ros.evaluation.summary import RunTrace  # noqa: E402

KIND_COLORS = {"fixed": "0.35", "movable": "tab:blue", "elastic": "tab:orange"}


def plot_run(trace: RunTrace, scenario: Scenario, summary: dict, output: Path) -> Path:
    """Write the two-panel PNG to ``output`` and return its path."""
    fig, (top, speed) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [1.3, 1]})
    table = scenario.table
    top.add_patch(Rectangle((table.center[0] - table.size[0] / 2, table.center[1] - table.size[1] / 2),
                            table.size[0], table.size[1], facecolor="#efe6d8", edgecolor="0.5"))
    for obj in scenario.objects:
        color = KIND_COLORS[obj.kind]
        top.add_patch(Circle((obj.x, obj.y), obj.radius, fill=False, linestyle="--", edgecolor=color))
        end = trace.object_end.get(obj.name, (obj.x, obj.y))
        top.add_patch(Circle(end, obj.radius, alpha=0.5, color=color, label=f"{obj.name} ({obj.kind})"))
    if trace.times.size:
        top.plot(trace.tool_positions[:, 0], trace.tool_positions[:, 1], color="tab:red", lw=1.5, label="tool path")
        top.plot(*trace.tool_positions[0, :2], "o", color="tab:red", label="start")
    for i, (target, entry) in enumerate(zip(scenario.targets, summary["targets"])):
        marker = "*" if entry["reached"] else "x"
        top.plot(*target, marker, color="tab:green", markersize=14)
        top.annotate(f"g{i + 1}", target, textcoords="offset points", xytext=(6, 6))
    top.set_aspect("equal")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_title(f"{scenario.name}: {summary['outcome']}, path {summary['path_length_m']:.2f} m")
    top.legend(loc="lower left", fontsize=8)
    speed.plot(trace.times, trace.tool_speeds * 1e3, color="tab:red", lw=1)
    for entry in summary["targets"]:
        if entry["reached"]:
            speed.axvline(entry["time_s"], color="tab:green", ls=":")
    speed.set_xlabel("sim time [s]")
    speed.set_ylabel("tool speed [mm/s]")
    speed.set_title(f"max {summary['max_tool_speed_mps'] * 1e3:.1f} mm/s; targets reached (dotted)")
    speed.grid(alpha=0.3)
    fig.tight_layout()
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=110)
    plt.close(fig)
    return output
