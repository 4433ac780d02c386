"""Taxel calibration: raw counts ↔ metres and newtons per taxel, the calibration file and its errors,
the tare and its refusals, the committed config/skin/calibration.yaml (imp_ros.core.skin.calibration)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import yaml

from imp_ros import paths
from imp_ros.core.skin.calibration import (
    Calibration,
    CalibrationError,
    TareRefused,
    check_matches,
    from_si,
    load_calibration,
    nominal_calibration,
    save_calibration,
    tare,
    to_si,
)
from imp_ros.core.skin.layout import default_layout_path, load_layout
from imp_ros.core.skin.protocol import PROXIMITY_NONE, RAW_MAX

IDS = np.arange(1000, 1012)
N = IDS.size
SHIPPED = paths.repo_root() / "config" / "skin" / "calibration.yaml"


@pytest.fixture
def cal() -> Calibration:
    return nominal_calibration(IDS, seed=3)


def all_valid() -> np.ndarray:
    return np.ones(N, bool)


# --- the nominal calibration --------------------------------------------------------------------


def test_nominal_calibration_has_the_device_scales_within_a_few_percent(cal: Calibration):
    assert np.all(np.abs(cal.proximity_gain / 25e-6 - 1) < 0.06)  # ≈ 25 µm/count
    assert np.all(np.abs(cal.force_gain / 5e-3 - 1) < 0.1)  # ≈ 5 mN/count
    assert np.all(np.abs(cal.force_offset / 200 - 1) <= 0.03)  # room below the unloaded count for noise
    assert np.all(np.abs(cal.proximity_offset / 40 - 1) <= 0.03)
    assert np.ptp(cal.force_gain) > 0 and np.ptp(cal.force_offset) > 0, "taxels should differ"


def test_nominal_calibration_reads_every_taxel_over_its_whole_span(cal: Calibration):
    assert np.all(cal.proximity_gain * (RAW_MAX - cal.proximity_offset) >= 0.10)
    assert np.all(cal.force_gain * (RAW_MAX - cal.force_offset) >= 20.0)


def test_nominal_calibration_is_reproducible_from_its_seed(cal: Calibration):
    again, other = nominal_calibration(IDS, seed=3), nominal_calibration(IDS, seed=4)
    np.testing.assert_array_equal(again.force_gain, cal.force_gain)
    assert not np.array_equal(other.force_gain, cal.force_gain)


def test_nominal_calibration_refuses_a_spread_that_is_not_a_small_fraction():
    with pytest.raises(CalibrationError, match="spread"):
        nominal_calibration(IDS, seed=0, spread=0.7)


# --- counts ↔ SI -------------------------------------------------------------------------------


def test_si_survives_the_round_trip_through_counts_within_half_a_count(cal: Calibration):
    rng = np.random.default_rng(0)
    for _ in range(200):
        distance, force = rng.uniform(0, 0.10, N), rng.uniform(0, 20.0, N)
        raw_p, raw_f = from_si(cal, distance, force)
        back_p, back_f = to_si(cal, raw_p, raw_f, all_valid())
        assert np.all(np.abs(back_p - distance) <= cal.proximity_gain / 2 + 1e-12)
        assert np.all(np.abs(back_f - force) <= cal.force_gain / 2 + 1e-12)


def test_counts_follow_gain_times_raw_minus_offset(cal: Calibration):
    raw_p = np.rint(cal.proximity_offset + 1000).astype(np.uint16)
    raw_f = np.rint(cal.force_offset + 400).astype(np.uint16)
    distance, force = to_si(cal, raw_p, raw_f, all_valid())
    np.testing.assert_allclose(distance, cal.proximity_gain * (raw_p - cal.proximity_offset))
    np.testing.assert_allclose(force, cal.force_gain * (raw_f - cal.force_offset))
    assert np.all(force > 1.5) and np.all(distance > 0.02)  # counts rise with distance and with force


def test_no_object_in_range_reads_infinitely_far(cal: Calibration):
    raw_p = np.full(N, PROXIMITY_NONE, np.uint16)
    distance, force = to_si(cal, raw_p, np.full(N, 200, np.uint16), all_valid())
    assert np.all(distance == np.inf) and np.all(np.isfinite(force))


def test_invalid_taxels_and_impossible_counts_read_nan(cal: Calibration):
    raw_p, raw_f = np.full(N, 1000, np.uint16), np.full(N, 1000, np.uint16)
    raw_p[1], raw_f[2] = RAW_MAX + 1, 60000  # impossible codes
    valid = all_valid()
    valid[0] = False
    distance, force = to_si(cal, raw_p, raw_f, valid)
    assert np.isnan(distance[:3]).all() and np.isnan(force[:3]).all()
    assert np.isfinite(distance[3:]).all() and np.isfinite(force[3:]).all()


def test_noise_below_the_zero_is_clipped_to_zero_force_and_distance(cal: Calibration):
    raw_f = np.floor(cal.force_offset - 5).astype(np.uint16)
    raw_p = np.floor(cal.proximity_offset - 5).astype(np.uint16)
    distance, force = to_si(cal, raw_p, raw_f, all_valid())
    assert np.all(force == 0.0) and np.all(distance == 0.0)


def test_from_si_marks_infinite_or_out_of_range_proximity_as_nothing_in_range(cal: Calibration):
    distance = np.full(N, 0.05)
    distance[0], distance[1], distance[2] = np.inf, 0.5, 0.09
    limits = np.full(N, 0.08)
    raw_p, raw_f = from_si(cal, distance, np.zeros(N), proximity_range=limits)
    assert raw_p.dtype == np.uint16 and raw_f.dtype == np.uint16
    assert raw_p[0] == raw_p[1] == raw_p[2] == PROXIMITY_NONE  # inf, beyond the counts, beyond the range
    assert np.all(raw_p[3:] <= RAW_MAX)
    no_range, _ = from_si(cal, distance, np.zeros(N))
    assert no_range[2] <= RAW_MAX and no_range[1] == PROXIMITY_NONE


def test_from_si_saturates_force_and_clips_penetration_at_the_raw_limits(cal: Calibration):
    raw_p, raw_f = from_si(cal, np.full(N, -0.01), np.full(N, 500.0))
    assert np.all(raw_p == 0) and np.all(raw_f == RAW_MAX)
    _, negative = from_si(cal, np.zeros(N), np.full(N, -0.02))  # noise below the zero stays representable
    assert np.all(negative < np.rint(cal.force_offset)) and np.all(negative > 0)


@pytest.mark.parametrize("field, bad", [("proximity", np.nan), ("proximity", -np.inf),
                                        ("force", np.nan), ("force", np.inf)])
def test_from_si_refuses_a_non_finite_value_naming_the_taxel(cal: Calibration, field: str, bad: float):
    distance, force = np.full(N, 0.05), np.ones(N)
    (distance if field == "proximity" else force)[4] = bad
    with pytest.raises(CalibrationError, match=f"{field}.* taxel {IDS[4]}"):
        from_si(cal, distance, force)


def test_readings_of_the_wrong_length_are_refused(cal: Calibration):
    with pytest.raises(CalibrationError, match=r"raw_force: expected shape \(12,\)"):
        to_si(cal, np.zeros(N, np.uint16), np.zeros(N - 1, np.uint16), all_valid())
    with pytest.raises(CalibrationError, match="force_n"):
        from_si(cal, np.zeros(N), np.zeros((2, N)))


# --- the Calibration itself ---------------------------------------------------------------------


def columns(cal: Calibration, **changes: object) -> dict[str, object]:
    names = ("ids", "proximity_offset", "proximity_gain", "force_offset", "force_gain")
    data = {name: getattr(cal, name) for name in names}
    data.update(changes)
    return data


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"force_gain": np.ones(N - 1)}, "force_gain has 11 entries"),
        ({"ids": np.r_[IDS[:-1], IDS[0]]}, "taxel id 1000 appears 2 times"),
        ({"ids": np.r_[IDS[:-1], -1]}, "ids"),
        ({"proximity_gain": np.r_[np.ones(N - 1), 0.0]}, "proximity_gain of taxel 1011: must be a finite number > 0"),
        ({"force_offset": np.r_[np.nan, np.ones(N - 1)]}, "force_offset of taxel 1000"),
        ({"proximity_offset": np.r_[np.ones(N - 1), RAW_MAX + 1]}, "proximity_offset of taxel 1011"),
    ],
)
def test_a_calibration_with_bad_columns_cannot_be_built(cal: Calibration, changes: dict, message: str):
    with pytest.raises(CalibrationError, match=message):
        Calibration(**columns(cal, **changes))


def test_a_calibration_is_read_only(cal: Calibration):
    with pytest.raises(ValueError):
        cal.force_offset[0] = 1.0


# --- the file -------------------------------------------------------------------------------------


def test_saved_calibration_loads_back_to_the_written_precision(cal: Calibration, tmp_path: Path):
    path = tmp_path / "calibration.yaml"
    save_calibration(cal, path, header="made by a test\nsecond line")
    assert path.read_text().startswith("# made by a test\n# second line\ntaxels:\n")
    back = load_calibration(path)
    np.testing.assert_array_equal(back.ids, cal.ids)
    assert back.ids.dtype == np.uint32
    np.testing.assert_allclose(back.force_offset, cal.force_offset, atol=5e-4)
    np.testing.assert_allclose(back.proximity_gain, cal.proximity_gain, rtol=1e-6)
    np.testing.assert_allclose(back.force_gain, cal.force_gain, rtol=1e-6)
    assert not list(tmp_path.glob("*.tmp")), "the temporary file should be renamed away"


def test_saving_into_a_missing_folder_names_the_file(cal: Calibration, tmp_path: Path):
    path = tmp_path / "absent" / "calibration.yaml"
    with pytest.raises(CalibrationError, match=f"{path}: cannot write"):
        save_calibration(cal, path)


def row(taxel_id: int = 1000, **changes: object) -> dict[str, object]:
    data: dict[str, object] = {"id": taxel_id, "proximity_offset": 40.0, "proximity_gain": 2.5e-5,
                               "force_offset": 200.0, "force_gain": 5e-3}
    data.update(changes)
    return data


@pytest.mark.parametrize(
    "text, message",
    [
        ("[1, 2]", "single key 'taxels'"),
        ("taxels: []", "non-empty list"),
        ("taxels: [1]", r"taxels\[0\]: expected a mapping"),
        (yaml.safe_dump({"taxels": [row(), {"id": 1001}]}), r"taxels\[1\]: missing key\(s\) \['proximity_offset'"),
        (yaml.safe_dump({"taxels": [row(colour=1)]}), r"unknown key\(s\) \['colour'\]"),
        (yaml.safe_dump({"taxels": [row(), row(1001, force_gain="high")]}),
         r"taxels\[1\] \(id 1001\).force_gain: expected a finite number"),
        (yaml.safe_dump({"taxels": [row(force_offset=float("nan"))]}),
         r"\(id 1000\).force_offset: expected a finite number"),
        (yaml.safe_dump({"taxels": [row(proximity_gain=10**400)]}), "an integer of 1329 bits"),
        (yaml.safe_dump({"taxels": [row(), row(1001, force_gain=-5e-3)]}),
         "force_gain of taxel 1001: must be a finite number > 0"),
        (yaml.safe_dump({"taxels": [row(), row()]}), "taxel id 1000 appears 2 times"),
        (yaml.safe_dump({"taxels": [row(True)]}), r"taxels\[0\].id: expected an integer"),
        (yaml.safe_dump({"taxels": [row(2**32)]}), r"taxels\[0\].id: expected an integer in 0\.\.4294967295"),
        ("taxels: [{id: 1", "not valid YAML"),
        ("taxels:\n  - {id: 1000, proximity_offset: 40, proximity_gain: 1e-05, force_offset: 200, force_gain: 0.005}",
         "proximity_gain: expected a finite number, got '1e-05'"),  # YAML 1.1: no '.' → a string
    ],
)
def test_a_malformed_calibration_file_is_refused_naming_file_field_and_taxel(tmp_path: Path, text: str, message: str):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(CalibrationError, match=message) as caught:
        load_calibration(path)
    assert str(caught.value).startswith(f"{path}: ")


def test_a_missing_or_binary_calibration_file_is_refused(tmp_path: Path):
    with pytest.raises(CalibrationError, match="cannot read calibration"):
        load_calibration(tmp_path / "absent.yaml")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(CalibrationError, match="not UTF-8"):
        load_calibration(binary)


# --- calibration against the layout ---------------------------------------------------------------


def test_matching_layout_ids_pass(cal: Calibration):
    check_matches(cal, IDS.astype(np.uint32))


@pytest.mark.parametrize(
    "layout_ids, message",
    [
        (np.r_[IDS, 2000], "no entry for layout taxel 2000"),
        (IDS[1:], "taxel 1000, which the layout lacks"),
        (np.r_[IDS[1], IDS[0], IDS[2:]], "order differs at index 0: layout has taxel 1001, calibration taxel 1000"),
    ],
)
def test_a_calibration_that_does_not_match_the_layout_names_the_first_mismatch(
    cal: Calibration, layout_ids: np.ndarray, message: str
):
    with pytest.raises(CalibrationError, match=message):
        check_matches(cal, layout_ids)


# --- tare -----------------------------------------------------------------------------------------


def quiet_samples(cal: Calibration, drift: float = 7.0, samples: int = 50, seed: int = 0):
    """Raw force samples (M, N) at rest, the zero moved by ``drift`` counts, 2 counts of noise; far proximity."""
    rng = np.random.default_rng(seed)
    force = np.rint(cal.force_offset + drift + rng.normal(0, 2.0, (samples, N)))
    proximity = np.full((samples, N), PROXIMITY_NONE, float)
    return force.astype(np.uint16), proximity.astype(np.uint16)


def test_tare_moves_each_force_offset_to_the_mean_of_its_resting_samples(cal: Calibration):
    force, proximity = quiet_samples(cal)
    tared = tare(cal, force, proximity)
    np.testing.assert_allclose(tared.force_offset, force.mean(axis=0))
    assert np.all(np.abs(tared.force_offset - (cal.force_offset + 7.0)) < 1.5)
    np.testing.assert_array_equal(tared.force_gain, cal.force_gain)
    np.testing.assert_array_equal(tared.proximity_offset, cal.proximity_offset)
    _, at_rest = to_si(tared, proximity[0], np.rint(tared.force_offset).astype(np.uint16), all_valid())
    assert np.all(at_rest < 0.5 * cal.force_gain + 1e-12)


def test_tare_ignores_invalid_samples(cal: Calibration):
    force, proximity = quiet_samples(cal)
    valid = np.ones(force.shape, bool)
    force[:5, 3] = RAW_MAX  # a fault burst on taxel 1003, marked invalid by the codec
    valid[:5, 3] = False
    tared = tare(cal, force, proximity, valid)
    assert tared.force_offset[3] == pytest.approx(force[5:, 3].mean())


def refusal(cal: Calibration, force: np.ndarray, proximity: np.ndarray, **options) -> TareRefused:
    with pytest.raises(TareRefused) as caught:
        tare(cal, force, proximity, **options)
    assert isinstance(caught.value, CalibrationError)
    return caught.value


def test_tare_is_refused_while_an_object_is_near(cal: Calibration):
    force, proximity = quiet_samples(cal)
    proximity[10:, 5] = np.rint(cal.proximity_offset[5] + 0.005 / cal.proximity_gain[5])  # 5 mm away
    refused = refusal(cal, force, proximity)
    assert refused.reason == "object near" and refused.taxel_ids == (IDS[5],)
    assert "1005" in str(refused)


def test_tare_is_refused_while_something_touches(cal: Calibration):
    force, proximity = quiet_samples(cal)
    force[20, [2, 8]] = np.rint(cal.force_offset[[2, 8]] + 2.0 / cal.force_gain[[2, 8]])  # 2 N
    refused = refusal(cal, force, proximity)
    assert refused.reason == "touched" and refused.taxel_ids == (IDS[2], IDS[8])


def test_tare_is_refused_while_the_force_is_unsteady(cal: Calibration):
    force, proximity = quiet_samples(cal)
    bump = np.rint(0.2 / cal.force_gain[6])  # ±0.2 N, below the touch threshold but far beyond the noise
    force[::2, 6] += bump.astype(np.uint16)
    refused = refusal(cal, force, proximity)
    assert refused.reason == "force unsteady" and refused.taxel_ids == (IDS[6],)


def test_tare_is_refused_with_too_few_valid_samples(cal: Calibration):
    force, proximity = quiet_samples(cal, samples=30)
    valid = np.ones(force.shape, bool)
    valid[:15, 9] = False
    refused = refusal(cal, force, proximity, valid=valid)
    assert refused.reason == "too few samples" and refused.taxel_ids == (IDS[9],)
    assert refusal(cal, force[:5], proximity[:5]).taxel_ids == tuple(IDS)


def test_tare_refuses_samples_of_the_wrong_shape(cal: Calibration):
    force, proximity = quiet_samples(cal)
    with pytest.raises(CalibrationError, match="disagree in shape"):
        tare(cal, force, proximity[:-1])
    with pytest.raises(CalibrationError, match=r"raw_force_samples: expected shape \(M, 12\)"):
        tare(cal, force[:, :-1], proximity)


# --- the committed file ---------------------------------------------------------------------------


def test_shipped_calibration_covers_the_layout_and_says_how_it_was_made():
    cal = load_calibration(SHIPPED)
    layout = load_layout(default_layout_path())
    check_matches(cal, layout.ids)
    assert SHIPPED.read_text().startswith("# Generated by tools/generate_skin_calibration.py")
    assert np.all(cal.proximity_gain * (RAW_MAX - cal.proximity_offset) >= layout.proximity_range * (1 - 1e-6))
    assert np.all(cal.force_gain * (RAW_MAX - cal.force_offset) >= layout.force_range * (1 - 1e-6))


def test_shipped_calibration_is_what_the_generator_writes(tmp_path: Path):
    spec = importlib.util.spec_from_file_location("generate_skin_calibration",
                                                  paths.repo_root() / "tools" / "generate_skin_calibration.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    first = SHIPPED.read_text().splitlines()[0]
    seed, spread = first.split("--seed ")[1].split()[0], first.split("--spread ")[1].split()[0]
    output = tmp_path / "calibration.yaml"
    assert tool.main(["--output", str(output), "--seed", seed, "--spread", spread]) == 0
    assert output.read_text() == SHIPPED.read_text(), "rerun tools/generate_skin_calibration.py"
