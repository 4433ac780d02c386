"""Offline tuning over a bag (imp_ros/evaluation/tuning.py) and sample-bag trimming (imp_ros/bag/trim.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from imp_ros.bag.reader import topic_counts
from imp_ros.bag.trim import TrimError, trim
from imp_ros.core.understanding.environment import EnvironmentParams
from imp_ros.evaluation.tuning import TuningError, main, parse_set, plot, run, table, with_values

SAMPLE = Path(__file__).resolve().parents[1] / "bags" / "movable_on_line"


def test_a_parameter_set_sets_nested_values_and_refuses_unknown_or_bad_ones():
    name, values = parse_set("cautious:classifier.confidence_threshold=0.95,forgetting=0.99,tracker.min_points=20")
    params = with_values(EnvironmentParams(), values)
    assert name == "cautious" and params.classifier.confidence_threshold == 0.95 and params.forgetting == 0.99
    assert params.tracker.min_points == 20 and isinstance(params.tracker.min_points, int)
    assert parse_set("default:") == ("default", {})
    with pytest.raises(TuningError, match="tracker.nope does not exist"):
        with_values(EnvironmentParams(), {"tracker.nope": "1"})
    with pytest.raises(TuningError, match="gate"):
        with_values(EnvironmentParams(), {"tracker.gate": "-1"})
    with pytest.raises(TuningError, match="not a float"):
        with_values(EnvironmentParams(), {"forgetting": "lots"})
    with pytest.raises(TuningError, match="key=value"):
        parse_set("x:forgetting")


def test_the_shipped_run_is_understood_and_a_stricter_threshold_changes_the_decision(tmp_path):
    results = run(SAMPLE, ["default:", "strict:classifier.confidence_threshold=0.99,classifier.gave_way_displacement=1"])
    default, strict = results["default"]["box"], results["strict"]["box"]
    assert default.label == "movable" and default.decided_at > 0.0 and default.pairs > 100
    assert strict.label == "unknown" and strict.pairs == default.pairs, "the same pairs, another decision"
    text = table(results)
    assert "| box |" in text and "movable" in text
    plot(results, tmp_path / "sigma.png")
    assert (tmp_path / "sigma.png").stat().st_size > 10_000


def test_the_command_prints_the_table_and_refuses_a_bad_set(capsys):
    main([str(SAMPLE), "--set", "a:forgetting=0.995"])
    assert "| box |" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="does not exist"):
        main([str(SAMPLE), "--set", "a:nope=1"])


def test_trim_copies_a_window_of_the_chosen_topics_and_refuses_missing_ones(tmp_path):
    copied = trim(SAMPLE, tmp_path / "small", ["/ground_truth/objects"], start=1.0, duration=1.0)
    counts = topic_counts(tmp_path / "small")
    assert list(counts) == ["/ground_truth/objects"] and counts["/ground_truth/objects"] == copied
    assert 80 <= copied <= 110, "about 1 s of a 100 Hz topic (bag time: receive stamps)"
    with pytest.raises(TrimError, match="not in"):
        trim(SAMPLE, tmp_path / "other", ["/nope"])
