"""The skin in the running graph: the fake hardware's simulated TacSuit → UDP frames → the driver
bridge → /skin/taxels and /skin/contacts, recorded. The probe meets a fixed post head-on
(config/scenarios/fixed_post.yaml): its proximity falls monotonically to contact, and the contact
force appears on the taxels that face the post."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from imp_ros.bag.reader import diagnostics_history, read_topic
from imp_ros.core.skin.layout import default_layout_path, load_layout
from imp_ros.core.skin.taxel_stream import STATUS_CONTACT, STATUS_NEAR

REPO = Path(__file__).resolve().parents[1]
POST = np.array([0.52, 0.0])  # m, the post's axis
SKIN_PERIOD = 0.005  # s: frame k is sensed at (k + 1) · 5 ms (fake_hardware skin_rate 200 Hz, physics 1 kHz)


def stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


@pytest.fixture(scope="module")
def post_run(tmp_path_factory) -> Path:
    """A lock-step run of fixed_post for 6 s of sim time (the second half lies past the clock alignment's
    2 s warm-up, ``ClockAlignment.min_span``); the bag folder."""
    folder = tmp_path_factory.mktemp("skin")
    scenario = yaml.safe_load((REPO / "config" / "scenarios" / "fixed_post.yaml").read_text())
    scenario["time_limit"] = 6.0
    (folder / "post.yaml").write_text(yaml.safe_dump(scenario))
    result = subprocess.run(
        [sys.executable, str(REPO / "bringup" / "bringup.py"), "--scenario", str(folder / "post.yaml"),
         "--record", str(folder / "run"), "--fast", "--no-plot", "--timeout", "240"],
        capture_output=True, text=True, timeout=300)
    assert "run over: timeout (scenario time limit" in result.stdout, result.stdout[-3000:] + result.stderr[-2000:]
    return folder / "run" / "bag"


@pytest.mark.graph
def test_probe_proximity_falls_monotonically_to_contact_with_the_post(post_run):
    layout = load_layout(default_layout_path())
    side = set(layout.ids[(np.array(layout.links) == "tool") & (np.abs(layout.normals[:, 2]) < 0.5)].tolist())
    times, nearest = [], []
    for _, msg in read_topic(post_run, "/skin/taxels"):
        rows = np.array([i in side for i in msg.ids]) & ((np.array(msg.status) & msg.VALID) > 0)
        if msg.stale or not rows.any():
            continue
        times.append(stamp(msg))
        nearest.append(np.min(np.array(msg.proximity)[rows]))
    times, nearest = np.array(times), np.array(nearest)
    assert times.size > 500
    seen = np.flatnonzero(np.isfinite(nearest))
    gap = POST[0] - 0.04 - 0.02 - 0.40  # post surface − probe surface at home: 6 cm
    assert seen.size and nearest[seen[0]] > gap - 0.005, "the post is seen from home, 6 cm away"
    touch = np.flatnonzero(nearest < 0.003)
    assert touch.size, f"no contact: nearest {np.nanmin(nearest):.4f} m"
    approach = slice(seen[0], touch[0] + 1)
    bins = np.floor((times[approach] - times[seen[0]]) / 0.1).astype(int)  # 0.1 s ≈ 4 mm at cruise, ≫ 0.5 mm noise
    medians = np.array([np.median(nearest[approach][bins == b]) for b in np.unique(bins)])
    assert medians.size >= 5
    assert np.all(np.diff(medians) < 0), np.round(medians, 4)


@pytest.mark.graph
def test_contact_force_appears_on_the_taxels_that_face_the_post(post_run):
    pressed = []
    for _, msg in read_topic(post_run, "/skin/contacts"):
        status = np.array(msg.status, dtype=np.uint8)
        assert np.all(status & (STATUS_CONTACT | STATUS_NEAR)), "only taxels that feel or see something"
        contact = (status & STATUS_CONTACT) != 0
        if contact.any():
            positions = np.array(msg.positions).reshape(-1, 3)[contact]
            normals = np.array(msg.normals).reshape(-1, 3)[contact]
            to_post = POST - positions[:, :2]
            facing = np.sum(normals[:, :2] * to_post, axis=1) / np.linalg.norm(to_post, axis=1)
            pressed.append((np.array(msg.force)[contact], facing))
    assert len(pressed) > 50, "the probe stays pressed on the post"
    forces = np.concatenate([f for f, _ in pressed])
    facing = np.concatenate([c for _, c in pressed])
    assert np.all(forces > 0.1)  # the bridge's contact threshold (config/driver_bridge.yaml)
    assert np.median([f.sum() for f, _ in pressed[len(pressed) // 2:]]) > 2.0, "the planner pushes with a few N"
    assert np.mean(facing > 0.7) > 0.95, "contact taxels face the post"


@pytest.mark.graph
def test_taxels_are_stamped_when_sensed(post_run):
    errors = np.array([stamp(msg) - (msg.sequence + 1) * SKIN_PERIOD for _, msg in read_topic(post_run, "/skin/taxels")])
    settled = errors[len(errors) // 2:]
    assert np.max(np.abs(settled)) < 1e-3, f"stamp error {np.max(np.abs(settled)) * 1e3:.3f} ms"


@pytest.mark.graph
def test_the_post_is_found_from_proximity_and_classified_fixed_by_touch(post_run):
    objects = [msg for _, msg in read_topic(post_run, "/understanding/objects")]
    models = [msg for _, msg in read_topic(post_run, "/understanding/contact_models")]
    last = objects[-1]
    assert len(last.ids) == 1, f"one object, got ids {list(last.ids)}"
    centre = np.array([last.x[0], last.y[0]])
    assert np.linalg.norm(centre - POST) < 0.01 and abs(last.radius[0] - 0.04) < 0.01
    assert last.classes[0] == last.INOPERABLE
    final = models[-1]
    assert list(final.object_ids) == [last.ids[0]] and final.classes[0] == "fixed" and final.pairs[0] > 20


@pytest.mark.graph
def test_the_understanding_counts_its_pairs_on_diagnostics(post_run):
    statuses = diagnostics_history(post_run).get("understanding", [])
    assert statuses, "no understanding diagnostics in the bag"
    last = statuses[-1]
    assert int(last["pairs"]) > 20 and int(last["models"]) == 1
    assert int(last["turned_pairs"]) <= int(last["pairs"]) and int(last["turned_episodes"]) >= 0
    assert int(last["split_readings"]) == 0, "one post: never two contacts in one reading"
