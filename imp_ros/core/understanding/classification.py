"""Object classes from a contact model (paper III-A/III-B): fixed, movable or elastic, or unknown.

The paper names operable objects O_m (movable, elastic) and inoperable ones O_f (fixed) and
classifies an object once the perception confidence σ is met. The rules are our reading:

- fixed: the contact point moved less than ``fixed_displacement`` [m] along the push direction
  while the force reached the safe probing force ``min_force`` [N]. No θ is needed (with Δx not
  excited, K is not identifiable anyway): decided before, and regardless of, the confidence.
- unknown: it moved less than that under less force (not probed hard enough yet), or σ is below
  ``confidence_threshold`` (0.8: every part of the model known to within 4.5 % of the rms force,
  see ``estimation``) while it moved less than ``gave_way_displacement`` [m] (3 cm).
- given way: an object that moved ``gave_way_displacement`` under the probe (whose force is at
  most F_safe) is operable whatever σ says: a spring that yields 3 cm to 7 N is softer than
  230 N/m, and a sliding object's pairs may never fit one model (it rubs on a neighbour, turns,
  jams and frees itself). Elastic or movable is then read from θ̂ by the tests below; probing on
  would only push it further.
- elastic: spring-like — K ≥ ``elastic_stiffness`` [N/m] and the spring explains a meaningful part
  of the force, K·span(Δx) ≥ ``spring_share`` · max F.
- movable: friction-like — it moved and the force did not build up with the displacement: the
  rest. The constant force is not tested on its own: on a steady push D·ẋ and C are nearly
  collinear, while their sum (the sliding force) and K are well determined.

``displacement_span`` is the caller's: the range of the contact point's displacement along n since
contact began. The range of raw samples grows with their noise and number (≈ 6 standard
deviations over 300 samples), so it should come from filtered positions when the noise is not
well below ``fixed_displacement``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from imp_ros.core.understanding.estimation import ContactModelEstimate

CLASSES = ("unknown", "fixed", "movable", "elastic")


class ClassificationError(ValueError):
    """A non-finite or negative force or displacement span, or a bad classifier parameter."""


@dataclass(frozen=True)
class ClassifierParams:
    """Thresholds: fixed_displacement [m], min_force [N], elastic_stiffness [N/m], spring_share and
    confidence_threshold (dimensionless), gave_way_displacement [m]."""

    fixed_displacement: float = 0.002
    min_force: float = 5.0
    elastic_stiffness: float = 20.0
    spring_share: float = 0.5
    confidence_threshold: float = 0.8
    gave_way_displacement: float = 0.03

    def __post_init__(self) -> None:
        """Every threshold finite and > 0; spring_share and confidence_threshold at most 1."""
        for name in ("fixed_displacement", "min_force", "elastic_stiffness", "spring_share", "confidence_threshold",
                     "gave_way_displacement"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ClassificationError(f"{name}: expected a finite value > 0, got {value!r}")
        for name in ("spring_share", "confidence_threshold"):
            if getattr(self, name) > 1.0:
                raise ClassificationError(f"{name}: expected at most 1, got {getattr(self, name)!r}")


def classify(estimate: ContactModelEstimate, max_force: float, displacement_span: float,
             params: ClassifierParams = ClassifierParams()) -> str:
    """One of CLASSES from the estimate, the largest force applied [N] and the contact point's
    displacement span along the push direction since contact began [m]."""
    for name, value in (("max_force", max_force), ("displacement_span", displacement_span)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ClassificationError(f"{name}: expected a finite value ≥ 0, got {value!r}")
    if displacement_span < params.fixed_displacement:
        return "fixed" if max_force >= params.min_force else "unknown"
    if estimate.confidence < params.confidence_threshold and displacement_span < params.gave_way_displacement:
        return "unknown"
    stiffness = estimate.stiffness
    if stiffness >= params.elastic_stiffness and stiffness * displacement_span >= params.spring_share * max_force:
        return "elastic"
    return "movable"
