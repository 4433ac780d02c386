"""Probing objects on the fake hardware, in-process (imp_ros.sim.probing): the simulated skin's frames
through the bridge core, contact pairs, least squares and the classifier give each object's class
and, for elastic ones, its stiffness K within 10 %; the confidence σ rises as pairs accumulate.

Elastic objects: 0.2 kg, friction 0.1 (their table friction and inertia are what the model y = KΔx
+ Dẋ + C does not hold; see the probing module's docstring). Movable objects: sliding forces
μ m g of 1.5 and 2.1 N, well above the skin's 0.2 N contact threshold.
"""

from __future__ import annotations

import numpy as np
import pytest

from imp_ros.core.scenario import ObjectSpec
from imp_ros.core.understanding.classification import ClassifierParams
from imp_ros.sim.probing import SkinSetup, default_setup, probe_object

pytestmark = pytest.mark.background  # in-process computation only: beside any test, at idle priority

DURATION = 4.0  # s of sim time per object (~1.6 s wall)
ELASTIC = [(50, 1), (50, 30), (200, 1), (200, 10), (800, 1), (800, 30), (2000, 1), (2000, 10), (2000, 30)]
CASES = (
    [ObjectSpec(f"elastic_K{k}_D{d}", 0.5, 0.05, "elastic", radius=0.04, height=0.1, mass=0.2, friction=0.1,
                stiffness=float(k), damping=float(d)) for k, d in ELASTIC]
    + [ObjectSpec("movable_light_grippy", 0.5, -0.05, "movable", radius=0.04, height=0.1, mass=0.3, friction=0.7),
       ObjectSpec("movable_heavy_slippery", 0.45, 0.1, "movable", radius=0.05, height=0.1, mass=0.5, friction=0.3),
       ObjectSpec("fixed_post", 0.5, 0.05, "fixed", radius=0.04, height=0.1),
       ObjectSpec("fixed_wide_post", 0.45, -0.1, "fixed", radius=0.06, height=0.1)]
)


@pytest.fixture(scope="module")
def setup() -> SkinSetup:
    return default_setup()


@pytest.mark.parametrize("spec", CASES, ids=[c.name for c in CASES])
def test_probing_finds_the_class_and_the_stiffness_and_confidence_rises(setup, spec):
    result = probe_object(spec, DURATION, seed=len(spec.name), setup=setup)
    assert len(result.pairs) > 0.8 * DURATION * 200 * 0.9, "the contact held for most of the probe at 200 Hz"
    assert result.classification == spec.kind
    history = result.confidence_history
    sigma = history[:, 1]
    if spec.kind == "elastic":
        assert result.estimate.stiffness == pytest.approx(spec.stiffness, rel=0.10)
    if spec.kind == "fixed":  # only the skin gives (10 kN/m, sim.world): under 1 mm at 7 N, well inside the 2 mm
        assert np.ptp([p.displacement for p in result.pairs]) < 0.5 * ClassifierParams().fixed_displacement
        return
    tenth = max(1, len(sigma) // 10)
    assert sigma[0] == 0.0, "no confidence from the first few pairs"
    assert sigma[:tenth].mean() < sigma[-tenth:].mean(), f"σ rises as pairs accumulate: {np.round(sigma[::8], 3)}"
    assert result.estimate.confidence >= 0.8


@pytest.mark.parametrize("stiffness, damping", [(200.0, 10.0), (2000.0, 30.0)])
def test_without_table_friction_the_damping_is_separated_from_the_stiffness(setup, stiffness, damping):
    """Δx and ẋ are measured apart (ẋ from q̇), so D is found as well as K; with table friction D also
    holds its equivalent damping ~4 μ m g / (π ω A), which is why the cases above do not check D."""
    spec = ObjectSpec("frictionless", 0.5, 0.05, "elastic", radius=0.05, height=0.1, mass=0.2, friction=0.0,
                      stiffness=stiffness, damping=damping)
    estimate = probe_object(spec, DURATION, seed=1, setup=setup).estimate
    # within the 10 %: the skin (30 kN/m, sim.world) in series reads 2000 N/m as ~1,900
    assert estimate.stiffness == pytest.approx(stiffness, rel=0.10)
    assert estimate.damping == pytest.approx(damping, rel=0.20)  # the series skin takes a share of it too
