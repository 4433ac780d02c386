"""The perception–motion loop in-process (imp_ros/sim/closed_loop.py) on random layouts it has never
seen (imp_ros/core/scenario_generation.py), judged by the issue's properties (imp_ros/sim/trial.py):
the parameters are the shipped ones, for every layout."""

from __future__ import annotations

import pytest

from imp_ros.core.scenario_generation import random_scenario, solvable
from imp_ros.sim.trial import TrialVerdict, run_trials

# the first this many seeds whose layout has a solution: the suite's share of the campaign
# (``python -m imp_ros.sim.trial --seeds 0-79``, docs/BENCHMARKS.md), which takes ~48 CPU-seconds a layout here
RANDOM_LAYOUTS = 10
RANDOM_TIME_LIMIT = 60.0  # s of sim time per layout
KNOWN_FAILURES: dict[int, str] = {}  # seed: why (docs/BENCHMARKS.md); strict: a fix makes the test fail until it goes


def solvable_seeds(count: int) -> list[int]:
    """The first ``count`` seeds, from 0, whose random layout has a solution (``solvable``)."""
    seeds, seed = [], 0
    while len(seeds) < count:
        if solvable(random_scenario(seed)):
            seeds.append(seed)
        seed += 1
    return seeds


SEEDS = solvable_seeds(RANDOM_LAYOUTS)
# the module's fixture runs every layout in the first test's setup: more than setup.cfg's 600 s per
# test on the machine of 2026-12-20 (about 3× slower than the one of 2026-12-15), and at idle priority
# it has only the CPU the other worker's tests leave
pytestmark = [pytest.mark.timeout(1800), pytest.mark.background]  # in-process: at idle priority, beside any test


@pytest.fixture(scope="module")
def random_verdicts() -> dict[int, TrialVerdict]:
    """The verdicts of the random layouts of ``SEEDS``, run on two worker processes."""
    scenarios = [random_scenario(seed) for seed in SEEDS]
    return dict(zip(SEEDS, run_trials(scenarios, RANDOM_TIME_LIMIT, workers=2)))


@pytest.mark.parametrize("seed", [pytest.param(seed, marks=pytest.mark.xfail(strict=True, reason=KNOWN_FAILURES[seed]))
                                  if seed in KNOWN_FAILURES else seed for seed in SEEDS])
def test_random_layouts_with_a_solution_are_solved_by_touch_with_the_same_properties(seed, random_verdicts):
    """1–6 objects of mixed kinds, never seen by the planner's parameters: every target reached, no
    force above 30 N, gentle first touches, fixed objects touched once and read fixed, operable ones
    read operable (``trial.judge``)."""
    verdict = random_verdicts[seed]
    assert verdict.passed, verdict.failures()
