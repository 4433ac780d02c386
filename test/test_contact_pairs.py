"""Contact pairs ψ = [Δx, ẋ, F] from skin readings (imp_ros.core.understanding.contact_pairs), on synthetic
readings: what each pair holds, and every kind of bad data rejected and counted, never made into a pair."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.skin.layout import default_layout_path, load_layout
from imp_ros.core.skin.taxel_kinematics import TaxelKinematics
from imp_ros.core.skin.taxel_stream import STATUS_CONTACT, STATUS_VALID, TaxelReading
from imp_ros.core.understanding.contact_pairs import ContactPairBuilder, PairParams

LAYOUT = load_layout(default_layout_path())
TOOL = np.flatnonzero(np.array(LAYOUT.links) == "tool")
Q = np.zeros(6)
HALF = math.radians(22.5)
SIDES = np.array([[math.cos(HALF), math.sin(HALF), 0.0], [math.cos(HALF), -math.sin(HALF), 0.0]])  # 45° apart
PARAMS = PairParams(confirm_readings=3, max_gap=2)


def reading(stamp: float, positions, normals=SIDES, forces=(1.5, 1.5), stale: bool = False,
            rows: np.ndarray | None = None) -> TaxelReading:
    """A reading of len(forces) tool taxels (world positions [m], normals, forces [N]) and one untouched taxel."""
    positions = np.vstack([np.asarray(positions, dtype=float).reshape(-1, 3), [[0.3, 0.3, 0.3]]])
    normals = np.vstack([np.asarray(normals, dtype=float).reshape(-1, 3), [[0.0, 1.0, 0.0]]])
    forces = np.append(np.asarray(forces, dtype=float), 0.0)
    status = np.where(forces > 0.2, STATUS_VALID | STATUS_CONTACT, STATUS_VALID).astype(np.uint8)
    rows = TOOL[: forces.size] if rows is None else np.append(rows, TOOL[-1])
    return TaxelReading(stamp, 0, LAYOUT.ids[rows], positions, normals, np.full(forces.size, np.inf), forces, status,
                        stale)


def side_contact(x: float) -> np.ndarray:
    """Two taxels 6 mm apart across the push direction +x, at x [m], 5 cm above the table."""
    return np.array([[x, 0.003, 0.05], [x, -0.003, 0.05]])


def no_contact(stamp: float) -> TaxelReading:
    return reading(stamp, side_contact(0.4), forces=(0.0, 0.0))


class Arm:
    """Readings of two side taxels of the probe placed by the kinematics, along a joint trajectory."""

    ROWS = TOOL[[7, 8]]  # 22.5° apart
    STEP = 0.002 * np.array([1.0, -0.5, 0.5, 0.3, 0.2, -0.4])  # rad per reading

    def __init__(self, robot, config) -> None:
        self.kinematics = TaxelKinematics(LAYOUT, robot)
        self.home = home_joint_positions(robot, config, 0.0)

    def q(self, k: int) -> np.ndarray:
        return self.home + k * self.STEP

    def reading(self, stamp: float, q: np.ndarray, forces=(1.5, 1.5)) -> TaxelReading:
        positions, normals = self.kinematics.world_taxels(q)
        return reading(stamp, positions[self.ROWS], normals[self.ROWS], forces, rows=self.ROWS)

    def centroid(self, q: np.ndarray, forces=(1.5, 1.5)) -> np.ndarray:
        return np.average(self.kinematics.world_taxels(q)[0][self.ROWS], axis=0, weights=forces)


@pytest.fixture
def builder(robot) -> ContactPairBuilder:
    return ContactPairBuilder(robot, LAYOUT, table_height=0.0, params=PARAMS)


@pytest.fixture
def arm(robot, config) -> Arm:
    return Arm(robot, config)


def test_displacement_is_the_travel_along_n_of_the_arm_point_where_the_contact_began(builder, arm):
    pairs = [builder.update(arm.reading(0.005 * k, arm.q(k)), arm.q(k), Q) for k in range(8)]
    assert pairs[0] is None and pairs[1] is None and pairs[2] is not None
    made = pairs[2:]
    n = made[0].direction
    expected = [(arm.centroid(arm.q(k)) - arm.centroid(arm.q(0)))[:2] @ n for k in range(2, 8)]
    np.testing.assert_allclose([p.displacement for p in made], expected, atol=1e-9)
    assert abs(made[-1].displacement) > 0.001
    np.testing.assert_allclose(made[-1].point, arm.centroid(arm.q(7))[:2], atol=1e-12)
    assert builder.counters.pairs == 6 and builder.counters.rejected["unconfirmed"] == 2


def test_the_force_moving_to_a_neighbouring_taxel_does_not_move_the_contact_point(builder, arm):
    q = arm.q(0)
    pairs = [builder.update(arm.reading(0.005 * k, q, forces), q, Q)
             for k, forces in enumerate([(2.0, 0.0)] * 3 + [(1.0, 1.0), (0.0, 2.0)])]
    assert [p.displacement for p in pairs[2:]] == pytest.approx([0.0] * 3, abs=1e-12)
    assert np.linalg.norm(pairs[-1].point - pairs[2].point) > 0.005, "the taxel centroid did jump"


def test_force_is_the_taxel_forces_along_the_force_weighted_push_direction(builder):
    for k in range(3):
        pair = builder.update(reading(0.005 * k, side_contact(0.45), forces=(3.0, 1.0)), Q, Q)
    weighted = 3.0 * SIDES[0, :2] + 1.0 * SIDES[1, :2]
    n = weighted / np.linalg.norm(weighted)
    np.testing.assert_allclose(pair.direction, n, atol=1e-12)
    assert pair.force == pytest.approx(3.0 * SIDES[0, :2] @ n + 1.0 * SIDES[1, :2] @ n, rel=1e-12)
    np.testing.assert_allclose(pair.point, [0.45, 0.003 * (3 - 1) / 4], atol=1e-12)


def test_velocity_is_the_arm_points_velocity_from_joint_velocities_not_from_differenced_positions(robot, arm):
    builder = ContactPairBuilder(robot, LAYOUT, 0.0, PARAMS)
    q, qdot, forces = arm.q(0), np.array([0.3, -0.2, 0.4, 0.5, -0.3, 0.6]), (2.0, 1.0)
    for k in range(3):
        pair = builder.update(arm.reading(0.005 * k, q, forces), q, qdot)
    eps = 1e-6
    expected = (arm.centroid(q + eps * qdot, forces) - arm.centroid(q - eps * qdot, forces)) / (2 * eps)
    assert pair.velocity == pytest.approx(expected[:2] @ pair.direction, rel=1e-5, abs=1e-9)
    assert abs(pair.velocity) > 0.05

    still = ContactPairBuilder(robot, LAYOUT, 0.0, PARAMS)  # the arm moves, the joints report q̇ = 0
    pairs = [still.update(arm.reading(0.005 * k, arm.q(k)), arm.q(k), np.zeros(6)) for k in range(5)]
    assert [p.velocity for p in pairs[2:]] == [0.0, 0.0, 0.0]
    assert abs(pairs[-1].displacement) > 0.001


def test_a_contact_shorter_than_the_confirmation_makes_no_pair_and_counts_a_flicker(builder):
    stamp = 0.0
    for run in (1, 2, 1, 2):
        for _ in range(run):
            stamp += 0.005
            assert builder.update(reading(stamp, side_contact(0.45)), Q, Q) is None
        stamp += 0.005
        assert builder.update(no_contact(stamp), Q, Q) is None
    assert builder.counters.flickers == 4 and builder.counters.pairs == 0 and builder.counters.episodes == 4
    assert builder.counters.rejected["unconfirmed"] == 6 and builder.counters.no_contact == 4


def test_a_short_gap_keeps_the_episode_and_a_long_one_restarts_the_displacement(builder, arm):
    stamp = iter(0.005 * k for k in range(1, 100))
    for _ in range(3):
        first = builder.update(arm.reading(next(stamp), arm.q(0)), arm.q(0), Q)
    for _ in range(PARAMS.max_gap):
        builder.update(no_contact(next(stamp)), arm.q(0), Q)
    pair = builder.update(arm.reading(next(stamp), arm.q(3)), arm.q(3), Q)
    n = first.direction
    travel = (arm.centroid(arm.q(3)) - arm.centroid(arm.q(0)))[:2] @ n
    assert pair.displacement == pytest.approx(travel, abs=1e-9) and pair.episode == 1 and builder.in_contact
    for _ in range(PARAMS.max_gap + 1):
        builder.update(no_contact(next(stamp)), arm.q(3), Q)
    assert not builder.in_contact
    again = [builder.update(arm.reading(next(stamp), arm.q(k)), arm.q(k), Q) for k in (3, 3, 3, 5)]
    assert again[:2] == [None, None] and again[2].displacement == pytest.approx(0.0, abs=1e-12)
    travel = (arm.centroid(arm.q(5)) - arm.centroid(arm.q(3)))[:2] @ again[2].direction
    assert again[3].episode == 2 and again[3].displacement == pytest.approx(travel, abs=1e-9)
    assert builder.counters.episodes == 2 and builder.counters.flickers == 0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("where", ["force", "position", "normal", "joint_position", "joint_velocity", "stamp"])
def test_non_finite_values_are_rejected_and_counted_not_folded_into_a_pair(builder, where, bad):
    for k in range(3):
        builder.update(reading(0.005 * k, side_contact(0.45)), Q, Q)
    positions, normals, forces = side_contact(0.451), SIDES.copy(), np.array([1.5, 1.5])
    q, qdot, stamp = Q.copy(), Q.copy(), 0.015
    target = {"force": (forces, 0), "position": (positions, (1, 0)), "normal": (normals, (0, 1)),
              "joint_position": (q, 2), "joint_velocity": (qdot, 3)}
    if where == "stamp":
        stamp = bad
    else:
        array, index = target[where]
        array[index] = bad
    assert builder.update(reading(stamp, positions, normals, forces), q, qdot) is None
    assert builder.last_rejection == "nonfinite" and builder.counters.rejected["nonfinite"] == 1
    pair = builder.update(reading(0.02, side_contact(0.452)), Q, Q)
    assert pair is not None and math.isfinite(pair.displacement) and builder.counters.pairs == 2


def test_an_invalid_taxel_far_from_the_contact_does_not_block_its_pairs(builder):
    for k in range(3):
        faulty = reading(0.005 * k, side_contact(0.45))
        faulty.force[-1], faulty.status[-1] = math.nan, 0  # the untouched taxel, 30 cm away, is faulty
        pair = builder.update(faulty, Q, Q)
    assert pair is not None and builder.counters.rejected["nonfinite"] == 0


def test_contact_with_the_table_is_rejected(builder):
    tip_down = builder.update(reading(0.005, [[0.45, 0.0, 0.03]], [[0.0, 0.0, -1.0]], (2.0,)), Q, Q)
    low = builder.update(reading(0.010, [[0.45, 0.003, 0.004], [0.45, -0.003, 0.004]]), Q, Q)
    assert tip_down is None and low is None and builder.counters.rejected["table"] == 2
    assert builder.counters.episodes == 0


def ring(bearings_deg, centre=(0.4, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Positions and outward normals of probe-ring taxels at ``bearings_deg``, 2 cm from the probe axis
    at ``centre``, 5 cm above the table."""
    b = np.radians(np.asarray(bearings_deg, dtype=float))
    normals = np.column_stack([np.cos(b), np.sin(b), np.zeros_like(b)])
    return np.array([*centre, 0.05]) + 0.02 * normals, normals


def test_a_probe_wedged_between_two_objects_gives_each_its_own_contact_and_episode(builder):
    """ψ is per object (eqs. 5–8): the arc pressed by each of two objects is its own contact, with its
    own n, F of its own taxels and Δx from its own start; the first object's episode goes on."""
    alone = [builder.update_all(reading(0.005 * (k + 1), *ring([0.0]), forces=(3.0,)), Q, Q) for k in range(4)]
    assert [len(p) for p in alone] == [0, 0, 1, 1]
    first = alone[-1][0]
    both = [builder.update_all(reading(0.025 + 0.005 * k, *ring([0.0, 120.0]), forces=(3.0, 2.0)), Q, Q)
            for k in range(4)]  # wedged: a second object presses the probe's side at 120°
    assert [len(p) for p in both] == [1, 1, 2, 2], "the second contact confirmed after 3 readings"
    assert all(p[0].episode == first.episode for p in both), "the first contact's episode goes on"
    second = both[-1][1]
    assert second.episode != first.episode and builder.counters.episodes == 2
    np.testing.assert_allclose(second.direction, [math.cos(math.radians(120.0)), math.sin(math.radians(120.0))],
                               atol=1e-12)
    assert second.force == pytest.approx(2.0) and both[-1][0].force == pytest.approx(3.0)
    assert builder.counters.split == 4 and builder.counters.rejected["ambiguous"] == 0
    assert builder.update(reading(0.05, *ring([0.0, 120.0]), forces=(3.0, 2.0)), Q, Q).episode == first.episode
    apart = np.array([[0.45, 0.03, 0.05], [0.45, -0.03, 0.05]])  # 6 cm apart across the push direction
    other = ContactPairBuilder(builder.robot, LAYOUT, 0.0, PARAMS)
    pairs = [other.update_all(reading(0.005 * (k + 1), apart, [[1.0, 0.0, 0.0]] * 2), Q, Q) for k in range(3)]
    assert len(pairs[-1]) == 2 and pairs[-1][0].episode != pairs[-1][1].episode


def test_a_contact_that_is_no_one_object_is_rejected_as_ambiguous_but_one_along_the_probe_is_not(builder):
    chain = ring([0.0, 50.0, 100.0])  # each linked to the next (50° apart), the ends 100° apart
    assert builder.update(reading(0.005, *chain, forces=(1.5, 1.5, 1.5)), Q, Q) is None
    assert builder.last_rejection == "ambiguous" and builder.counters.rejected["ambiguous"] == 1
    assert builder.counters.episodes == 0
    along = np.array([[0.45, 0.0, 0.04], [0.45, 0.0, 0.10]])  # one object touching the probe over 6 cm of height
    pairs = [builder.update(reading(0.015 + 0.005 * k, along, [[1.0, 0.0, 0.0]] * 2), Q, Q) for k in range(3)]
    assert pairs[-1] is not None and builder.counters.rejected["ambiguous"] == 1


def test_stale_and_out_of_order_readings_are_rejected(builder):
    assert builder.update(reading(0.005, side_contact(0.45), stale=True), Q, Q) is None
    assert builder.last_rejection == "stale"
    builder.update(reading(0.010, side_contact(0.45)), Q, Q)
    assert builder.update(reading(0.010, side_contact(0.45)), Q, Q) is None
    assert builder.last_rejection == "out_of_order"
    assert builder.counters.rejected["stale"] == 1 and builder.counters.rejected["out_of_order"] == 1
