"""Contact-model estimation (paper III-A, eqs. 5, 9–15): least squares for θ = [K, D, C] per object.

Paper → code (the displayed equations counted from the target domain, eq. 1, in the reference
text; each is quoted, so another numbering can be matched):

- eq. 5, ψ = [Δx_m, ẋ, F_m]: ``displacement``, ``velocity``, ``force``; h = [Δx_m, ẋ_m, 1] is the
  regressor row (``regressors``) and y = F_m the output.
- eq. 9, Y = H θ + V: H the stacked rows h, Y the stacked forces, V the force noise (std σ̂).
- θ = [K, D, C]: ``theta`` = [stiffness K [N/m], damping D [N·s/m], constant force C [N]].
- eqs. 10–14, θ̂ = (HᵀH)⁻¹HᵀY: solved without forming HᵀH — a QR (batch) or a Givens-rotation
  update of the same triangular factor R (recursive), then an SVD of R with scaled columns.
- eq. 15, J1 = Yᵀ(I − H(HᵀH)⁻¹Hᵀ)Y: ``criterion``, the residual sum of squares [N²].
- σ(θ, θ⁻¹), the perception confidence of the contact-modelling problem (section II):
  ``confidence`` (the paper gives no formula; ours is below).

Our reading of the model: per object, scalar pairs along the push direction n (unit, in the table
plane): Δx_m [m] the contact point's displacement along n since contact began (the paper's eq. 6
writes a one-step difference; summed from contact onset it is the spring's compression), ẋ_m
[m/s] the contact point's velocity along n, F_m [N] the force the robot applies along n (≥ 0 while
pushing), and F_m = K Δx_m + D ẋ_m + C + v. Movable objects: K ≈ 0, C ≈ μ m g (sliding
friction); elastic: K, D > 0, C ≈ 0 (no preload at contact onset); fixed: Δx ≈ 0 under a rising
force, which leaves the Δx column unexcited — the classifier decides that from the displacement
alone. The regressors must come from independent measurements: the authors' public code derived
ẋ as a fixed multiple of Δx, which makes H rank-deficient and K, D inseparable; here that shows
as an infinite ``condition`` and confidence 0.

Parameter covariance: Σ = σ̂² (HᵀH)⁻¹ with σ̂² = J1 / (n − 3), computed as σ̂² D⁻¹ V S⁻² Vᵀ D⁻¹
from the SVD U S Vᵀ of R D⁻¹ (D: the column norms of H). ``condition`` is S_max / S_min of that
column-scaled factor (∞ when a column is never excited or two are collinear).

Perception confidence (ours): the uncertainty of each part of the model over the range the data
covered, relative to the force level — u_K = std(K)·span(Δx), u_D = std(D)·span(ẋ) and the
uncertainty of the model's mean force √(h̄ᵀ Σ h̄) (h̄ the mean regressor), each divided by the rms
force F_rms — and

    σ = exp(−max(u_K, u_D, u_F̄) / (F_rms · tolerance)),

set to 0 with fewer than ``min_pairs`` (weighted) pairs or a condition above ``max_condition``. It rises as
pairs accumulate (the standard errors shrink as 1/√n) and with excitation (a wider span of a
regressor determines its coefficient better), and falls with the residual. Measuring each
coefficient through its contribution, not its relative error, keeps σ meaningful for a movable
object (K ≈ 0, no relative error) and for a coefficient whose contribution is negligible. With the
defaults, σ ≥ 0.8 (the classifier's threshold) means every part is known to within 4.5 % of the
rms force: for a spring pushed from contact onset, std(K)/K ≲ 2.6 %, so K is within 10 % with a
margin of about 4 standard errors.

Least squares takes all noise to be in F. Noise of standard deviation s_x in the measured Δx
biases K towards 0 by the factor ≈ s_x² / var⊥(Δx) (errors in variables; var⊥ the weighted
variance of Δx not explained by ẋ and 1, = 1 / (Σλ^k [(HᵀH)⁻¹]_00)), which the residual does not
reveal: with 0.5 mm of noise on a 5 mm push K came out 11 % low at σ = 0.85. When the regressors'
noise is declared (``ConfidenceParams.displacement_noise``, ``velocity_noise``), u_K and u_D add
that bias, |K| s_x² / var⊥(Δx) · span(Δx) (and likewise for D), to the standard error.

Before 4 pairs (no residual degree of freedom) an estimate has σ̂ = ∞, an infinite covariance and
confidence 0; malformed input (NaN, ±inf, mismatched shapes) raises ``EstimationError`` in the
batch solve and is counted in ``RecursiveEstimator.rejected``.

With forgetting λ < 1 (recursive form), the pair k updates back carries weight λ^k in every sum
(R, J1, the mean regressor, the rms force); n − 3 becomes Σλ^k − 3. The spans are the
displacement and velocity ranges since the estimator started.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Relative singular value below which a direction of the scaled regressors counts as absent.
RANK_TOLERANCE = 1e-12


class EstimationError(ValueError):
    """Malformed pairs (non-finite, mismatched shapes) or a bad estimator parameter."""


@dataclass(frozen=True)
class ConfidenceParams:
    """Gates and scale of the perception confidence σ.

    min_pairs: (weighted) pairs needed before σ > 0; max_condition: largest condition of the
    column-scaled regressors still trusted; tolerance: relative uncertainty (of the rms force) at
    which σ = 1/e; displacement_noise [m], velocity_noise [m/s]: the regressors' measurement noise
    (standard deviations), when known, for the errors-in-variables bias (0: not counted).
    """

    min_pairs: int = 20
    max_condition: float = 1e6
    tolerance: float = 0.2
    displacement_noise: float = 0.0
    velocity_noise: float = 0.0

    def __post_init__(self) -> None:
        """min_pairs ≥ 4 (σ̂ needs a residual degree of freedom), max_condition ≥ 1, tolerance > 0,
        noises ≥ 0."""
        checks = (("min_pairs", self.min_pairs, self.min_pairs >= 4), ("max_condition", self.max_condition,
                  self.max_condition >= 1.0), ("tolerance", self.tolerance, self.tolerance > 0.0),
                  ("displacement_noise", self.displacement_noise, self.displacement_noise >= 0.0),
                  ("velocity_noise", self.velocity_noise, self.velocity_noise >= 0.0))
        for name, value, valid in checks:
            if not (math.isfinite(value) and valid):
                raise EstimationError(f"{name}: out of range, got {value!r}")


@dataclass(frozen=True)
class ContactModelEstimate:
    """θ̂ = [K [N/m], D [N·s/m], C [N]] with its covariance, criterion J1 [N²] and confidence.

    noise_std σ̂ [N]; pairs: accepted pairs; weight: their summed forgetting weights (= pairs when
    λ = 1); condition: of the column-scaled regressors; displacement_span [m], velocity_span
    [m/s]: ranges covered; force_scale [N]: weighted rms force; confidence σ ∈ [0, 1].
    """

    theta: np.ndarray
    covariance: np.ndarray
    criterion: float
    noise_std: float
    pairs: int
    weight: float
    condition: float
    displacement_span: float
    velocity_span: float
    force_scale: float
    confidence: float

    @property
    def stiffness(self) -> float:
        """K [N/m]."""
        return float(self.theta[0])

    @property
    def damping(self) -> float:
        """D [N·s/m]."""
        return float(self.theta[1])

    @property
    def constant_force(self) -> float:
        """C [N]."""
        return float(self.theta[2])


def regressors(displacement: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """H (n, 3): rows h = [Δx_m [m], ẋ_m [m/s], 1] (eq. 9). Raises EstimationError on bad input."""
    dx = np.asarray(displacement, dtype=float)
    v = np.asarray(velocity, dtype=float)
    if dx.ndim != 1 or v.shape != dx.shape:
        raise EstimationError(f"displacement and velocity: expected two 1-D arrays of one length, got shapes "
                              f"{dx.shape} and {v.shape}")
    if not (np.isfinite(dx).all() and np.isfinite(v).all()):
        raise EstimationError(f"displacement/velocity: non-finite values at pairs "
                              f"{np.flatnonzero(~(np.isfinite(dx) & np.isfinite(v))).tolist()}")
    return np.column_stack((dx, v, np.ones_like(dx)))


def relative_uncertainty(
    theta: np.ndarray,
    inverse_gram: np.ndarray,
    variance: float,
    weight: float,
    mean_regressor: np.ndarray,
    spans: tuple[float, float],
    force_scale: float,
    params: ConfidenceParams,
) -> float:
    """max(u_K, u_D, u_F̄) / F_rms, dimensionless (see the module docstring); ∞ when undetermined.

    inverse_gram: (HᵀH)⁻¹; variance σ̂² [N²]; spans: (Δx [m], ẋ [m/s]); force_scale F_rms [N].
    A coefficient's contribution counts its standard error and its errors-in-variables bias.
    """
    if not (0.0 < force_scale < math.inf and math.isfinite(variance) and np.isfinite(inverse_gram).all()):
        return math.inf
    parts = [math.sqrt(max(variance * float(mean_regressor @ inverse_gram @ mean_regressor), 0.0))]
    for j, (span, noise) in enumerate(zip(spans, (params.displacement_noise, params.velocity_noise))):
        standard_error = math.sqrt(max(variance * inverse_gram[j, j], 0.0))
        bias = abs(float(theta[j])) * noise * noise * weight * inverse_gram[j, j]
        parts.append((standard_error + bias) * span)
    return max(parts) / force_scale


def confidence(weight: float, condition: float, relative: float, params: ConfidenceParams) -> float:
    """σ = exp(−relative / tolerance) ∈ [0, 1]; 0 below ``min_pairs`` (weighted) or above ``max_condition``."""
    if weight < params.min_pairs or not condition <= params.max_condition or not math.isfinite(relative):
        return 0.0
    return math.exp(-relative / params.tolerance)


def estimate_from_factor(
    factor: np.ndarray,
    projected: np.ndarray,
    remainder: float,
    pairs: int,
    sums: tuple[float, float, float, float],
    spans: tuple[float, float],
    params: ConfidenceParams,
) -> ContactModelEstimate:
    """The estimate from H = QR: R (3, 3), z = QᵀY (3,), remainder ‖(I − QQᵀ)Y‖² [N²], and the data summary.

    sums: weighted (Σλ^k, ΣΔx [m], Σẋ [m/s], ΣF² [N²]); spans: (Δx span [m], ẋ span [m/s]).
    θ̂ = R⁻¹z through the SVD of R D⁻¹ (minimum-norm when rank-deficient); J1 = remainder +
    ‖z − Rθ̂‖² (eq. 15, exact also when R is singular).
    """
    scale = np.sqrt((factor * factor).sum(axis=0))
    scale[scale == 0.0] = 1.0
    u, s, vt = np.linalg.svd(factor / scale)
    kept = s > RANK_TOLERANCE * s[0]
    condition = float(s[0] / s[-1]) if s[-1] > 0.0 else math.inf
    inverse = np.where(kept, 1.0 / np.where(kept, s, 1.0), 0.0)
    theta = (vt.T @ (inverse * (u.T @ projected))) / scale
    misfit = projected - factor @ theta
    criterion = float(remainder + misfit @ misfit)
    weight, displacement_sum, velocity_sum, force_square_sum = sums
    variance = criterion / (weight - 3.0) if weight > 3.0 else math.inf
    full_rank = bool(kept.all())
    root = vt.T * inverse / scale[:, None]
    inverse_gram = root @ root.T if full_rank else np.full((3, 3), math.inf)
    covariance = variance * inverse_gram if full_rank and math.isfinite(variance) else np.full((3, 3), math.inf)
    if weight > 0.0:
        mean = np.array([displacement_sum / weight, velocity_sum / weight, 1.0])
        force_scale = math.sqrt(force_square_sum / weight)
    else:
        mean, force_scale = np.zeros(3), 0.0
    relative = relative_uncertainty(theta, inverse_gram, variance, weight, mean, spans, force_scale, params)
    return ContactModelEstimate(
        theta=theta, covariance=covariance, criterion=criterion, noise_std=math.sqrt(variance),
        pairs=pairs, weight=float(weight), condition=condition, displacement_span=float(spans[0]),
        velocity_span=float(spans[1]), force_scale=force_scale,
        confidence=confidence(weight, condition, relative, params),
    )


def batch_estimate(displacement: np.ndarray, velocity: np.ndarray, force: np.ndarray,
                   params: ConfidenceParams = ConfidenceParams()) -> ContactModelEstimate:
    """θ̂ from all pairs at once (eqs. 13, 15) by a QR of H. Inputs in m, m/s, N.

    Raises EstimationError on non-finite values or mismatched shapes; fewer than 4 pairs give an
    estimate with confidence 0.
    """
    h = regressors(displacement, velocity)
    y = np.asarray(force, dtype=float)
    if y.shape != (h.shape[0],):
        raise EstimationError(f"force: expected shape ({h.shape[0]},), got {y.shape}")
    if not np.isfinite(y).all():
        raise EstimationError(f"force: non-finite values at pairs {np.flatnonzero(~np.isfinite(y)).tolist()}")
    n = h.shape[0]
    q, factor = np.linalg.qr(np.vstack((h, np.zeros((max(3 - n, 0), 3)))))
    projected = q[:n].T @ y
    outside = y - q[:n] @ projected
    sums = (float(n), float(h[:, 0].sum()), float(h[:, 1].sum()), float(y @ y))
    spans = (float(np.ptp(h[:, 0])), float(np.ptp(h[:, 1]))) if n else (0.0, 0.0)
    return estimate_from_factor(factor, projected, float(outside @ outside), n, sums, spans, params)


class RecursiveEstimator:
    """θ̂ updated pair by pair (the recursive form of eq. 14) with forgetting factor λ ∈ (0, 1].

    Square-root information form: the triangular factor R of the λ-weighted H, z = QᵀY and the
    remainder of J1 are updated by three Givens rotations per pair, never forming or inverting
    HᵀH; with λ = 1 it equals ``batch_estimate`` over the same pairs up to rounding, and needs no
    prior. ``update`` is O(1) in plain floats; ``estimate`` costs one 3×3 SVD.
    """

    def __init__(self, forgetting: float = 1.0, params: ConfidenceParams = ConfidenceParams()) -> None:
        """forgetting λ ∈ (0, 1]: weight of the past per pair (memory ≈ 1 / (1 − λ) pairs)."""
        if not (math.isfinite(forgetting) and 0.0 < forgetting <= 1.0):
            raise EstimationError(f"forgetting: expected a factor in (0, 1], got {forgetting!r}")
        self.forgetting = forgetting
        self.params = params
        self._root = math.sqrt(forgetting)
        self._rows = [[0.0] * 4 for _ in range(3)]  # [R | z], upper triangular
        self._remainder = 0.0
        self._weight = 0.0
        self._sums = [0.0, 0.0, 0.0]  # λ-weighted ΣΔx, Σẋ, ΣF²
        self._low = [math.inf, math.inf]
        self._high = [-math.inf, -math.inf]
        self.pairs = 0
        self.rejected = 0

    def update(self, displacement: float, velocity: float, force: float) -> bool:
        """Add one pair (Δx_m [m], ẋ_m [m/s], F_m [N]); whether accepted (a non-finite pair is
        rejected and counted in ``rejected``)."""
        if not (math.isfinite(displacement) and math.isfinite(velocity) and math.isfinite(force)):
            self.rejected += 1
            return False
        lam, root = self.forgetting, self._root
        row = [displacement, velocity, 1.0, force]
        for i, r in enumerate(self._rows):
            if root != 1.0:
                for j in range(i, 4):
                    r[j] *= root
            a = row[i]
            if a == 0.0:
                continue
            rho = math.hypot(r[i], a)
            c, s = r[i] / rho, a / rho
            r[i] = rho
            for j in range(i + 1, 4):
                rj, aj = r[j], row[j]
                r[j] = c * rj + s * aj
                row[j] = c * aj - s * rj
        self._remainder = lam * self._remainder + row[3] * row[3]
        self._weight = lam * self._weight + 1.0
        sums = self._sums
        sums[0] = lam * sums[0] + displacement
        sums[1] = lam * sums[1] + velocity
        sums[2] = lam * sums[2] + force * force
        for k, value in enumerate((displacement, velocity)):
            self._low[k] = min(self._low[k], value)
            self._high[k] = max(self._high[k], value)
        self.pairs += 1
        return True

    def estimate(self) -> ContactModelEstimate:
        """The current θ̂ with covariance, J1, σ̂ and confidence (confidence 0 before 4 pairs)."""
        rows = np.array(self._rows)
        spans = (self._high[0] - self._low[0], self._high[1] - self._low[1]) if self.pairs else (0.0, 0.0)
        return estimate_from_factor(rows[:, :3], rows[:, 3], self._remainder, self.pairs,
                                    (self._weight, *self._sums), spans, self.params)
