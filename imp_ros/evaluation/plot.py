"""The run plot (PNG, headless): what the run did, from the bag, in four panels.

(a) top view: the table, each object's true disc at the start (outline) and at the end (filled, by
true kind), the understanding's final tracks (dashed circles, by estimated class), the tool path
with the contact starts marked on it, the targets; (b) the planner's intent over time
(/planner/intent: approach or perceive), or a note when the bag has none; (c) the true contact force
per object over time, with the threshold and each episode's initial (impact) force marked; (d) the
tool speed over time, targets reached dotted. Time axes are sim time [s], shared.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (backend first)
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Rectangle  # noqa: E402

from imp_ros.core.scenario import Scenario  # noqa: E402
from imp_ros.evaluation.summary import CONTACT_THRESHOLD, INTENT_TOPIC, RunTrace, run_contacts  # noqa: E402

KIND_COLORS = {"fixed": "0.35", "movable": "tab:blue", "elastic": "tab:orange"}
CLASS_COLORS = {**KIND_COLORS, "unknown": "tab:purple"}  # estimated classes; a correct one has its kind's colour
LINE_STYLES = ("-", "--", "-.", ":")  # objects of the same kind in the force panel


def _top_view(ax, trace: RunTrace, scenario: Scenario, summary: dict, contacts: list) -> None:
    """Panel (a): table, true objects at start and end, final estimated tracks, tool path, contacts, targets."""
    table = scenario.table
    ax.add_patch(Rectangle((table.center[0] - table.size[0] / 2, table.center[1] - table.size[1] / 2),
                           table.size[0], table.size[1], facecolor="#efe6d8", edgecolor="0.5"))
    for obj in scenario.objects:
        color = KIND_COLORS[obj.kind]
        start = trace.object_start.get(obj.name, (obj.x, obj.y))
        end = trace.object_end.get(obj.name, (obj.x, obj.y))
        ax.add_patch(Circle(start, obj.radius, fill=False, lw=1.2, edgecolor=color))
        ax.add_patch(Circle(end, obj.radius, alpha=0.45, color=color))
        ax.annotate(obj.name, end, ha="center", va="center", fontsize=8)
    estimated = {entry["track_id"]: entry["estimated_class"] for entry in summary.get("objects", [])
                 if entry.get("track_id") is not None}
    tracks = trace.tracks
    if tracks is not None:
        for track, x, y, r in zip(tracks.ids[tracks.final], *tracks.xy[tracks.final].T, tracks.radius[tracks.final]):
            model = trace.models.get(int(track))
            label = model.label if model is not None else estimated.get(int(track), "unknown")
            ax.add_patch(Circle((x, y), r, fill=False, ls="--", lw=1.5, edgecolor=CLASS_COLORS.get(label, "k")))
    if trace.times.size:
        path = trace.tool_positions
        ax.plot(path[:, 0], path[:, 1], color="tab:red", lw=1.5)
        ax.plot(*path[0, :2], "o", color="tab:red")
        for episode in contacts:
            x = np.interp(episode.start_s, trace.times, path[:, 0])
            y = np.interp(episode.start_s, trace.times, path[:, 1])
            ax.plot(x, y, "X", color="k", markersize=8)
    for i, (target, entry) in enumerate(zip(scenario.targets, summary["targets"])):
        ax.plot(*target, "*" if entry["reached"] else "x", color="tab:green", markersize=14)
        ax.annotate(f"g{i + 1}", target, textcoords="offset points", xytext=(6, 6))
    handles = [Patch(color=c, alpha=0.45, label=f"{k} (true, end)") for k, c in KIND_COLORS.items()]
    handles += [
        Patch(fill=False, edgecolor="0.2", label="true, start"),
        *(Patch(fill=False, ls="--", edgecolor=c, label=f"estimate: {k}") for k, c in CLASS_COLORS.items()),
        Line2D([], [], color="tab:red", marker="o", markevery=[0], label="tool path (from start)"),
        Line2D([], [], ls="", marker="X", color="k", label="contact start"),
        Line2D([], [], ls="", marker="*", color="tab:green", markersize=10, label="target (x: not reached)"),
    ]
    ax.legend(handles=handles, loc="lower left", fontsize=7, ncol=2)
    margin = 0.03
    ax.set_xlim(table.center[0] - table.size[0] / 2 - margin, table.center[0] + table.size[0] / 2 + margin)
    ax.set_ylim(table.center[1] - table.size[1] / 2 - margin, table.center[1] + table.size[1] / 2 + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    growth = (summary.get("free_space") or {}).get("growth_percent")
    free = f", free space {growth:+.1f} %" if growth is not None else ""
    ax.set_title(f"(a) {scenario.name}: {summary['outcome']}, path {summary['path_length_m']:.2f} m{free}")


def _intent(ax, trace: RunTrace) -> None:
    """Panel (b): approach (0) / perceive (1) as a step plot, or a note without /planner/intent."""
    intent = trace.intent
    if intent is None:
        ax.text(0.5, 0.5, f"no {INTENT_TOPIC}", transform=ax.transAxes, ha="center", va="center", color="0.4")
    else:
        ax.step(intent.times, intent.intent, where="post", color="tab:purple", lw=1.2)
        ax.fill_between(intent.times, 0, intent.intent, step="post", color="tab:purple", alpha=0.2)
    ax.set_yticks([0, 1], ["approach", "perceive"])
    ax.set_ylim(-0.2, 1.2)
    ax.set_title("(b) planner intent")
    ax.grid(alpha=0.3)


def _forces(ax, trace: RunTrace, scenario: Scenario, contacts: list) -> None:
    """Panel (c): true contact force per object, threshold, initial contact forces marked."""
    kinds = {obj.name: obj.kind for obj in scenario.objects}
    seen: dict[str, int] = {}
    for name, truth in trace.objects.items():
        kind = kinds.get(name, truth.kind)
        style = LINE_STYLES[seen.get(kind, 0) % len(LINE_STYLES)]
        seen[kind] = seen.get(kind, 0) + 1
        ax.plot(truth.times, truth.force, ls=style, lw=1, color=KIND_COLORS.get(kind, "k"), label=f"{name} ({kind})")
    for episode in contacts:
        ax.plot(episode.initial_time_s, episode.initial_force_n, "v", color="k", markersize=6)
    ax.axhline(CONTACT_THRESHOLD, color="0.5", ls=":", lw=0.8)
    ax.plot([], [], "v", color="k", label="initial contact force")
    if not trace.objects:
        ax.text(0.5, 0.5, "no ground truth", transform=ax.transAxes, ha="center", va="center", color="0.4")
    ax.set_ylabel("contact force [N]")
    ax.set_title(f"(c) true contact force ({len(contacts)} contacts; threshold {CONTACT_THRESHOLD} N dotted)")
    ax.legend(loc="upper right", fontsize=7)
    ax.grid(alpha=0.3)


def _speed(ax, trace: RunTrace, summary: dict) -> None:
    """Panel (d): planar tool speed, targets reached dotted."""
    ax.plot(trace.times, trace.tool_speeds * 1e3, color="tab:red", lw=1)
    for entry in summary["targets"]:
        if entry["reached"]:
            ax.axvline(entry["time_s"], color="tab:green", ls=":")
    ax.set_xlabel("sim time [s]")
    ax.set_ylabel("tool speed [mm/s]")
    ax.set_title(f"(d) tool speed, max {summary['max_tool_speed_mps'] * 1e3:.1f} mm/s; targets reached (dotted)")
    ax.grid(alpha=0.3)


def plot_run(trace: RunTrace, scenario: Scenario, summary: dict, output: Path) -> Path:
    """Write the four-panel PNG to ``output`` and return its path."""
    fig = plt.figure(figsize=(15, 8))
    grid = fig.add_gridspec(3, 2, width_ratios=[1.25, 1], height_ratios=[0.6, 1, 1])
    top = fig.add_subplot(grid[:, 0])
    intent = fig.add_subplot(grid[0, 1])
    force = fig.add_subplot(grid[1, 1], sharex=intent)
    speed = fig.add_subplot(grid[2, 1], sharex=intent)
    contacts = run_contacts(trace.objects)
    _top_view(top, trace, scenario, summary, contacts)
    _intent(intent, trace)
    _forces(force, trace, scenario, contacts)
    _speed(speed, trace, summary)
    if trace.times.size:
        intent.set_xlim(trace.times[0], trace.times[-1])
    fig.tight_layout()
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=100)
    plt.close(fig)
    return output
