"""Robust circle fit of an object's outline (paper III-A: objects "defined by plane geometry").

Paper → code: an object O_i of the object domain 𝒪 is a disc in the table plane, centre c [m] (2,)
(``centre``) and radius r [m] (``radius``); its side points p_j [m] have the geometric residual
e_j = ‖p_j − c‖ − r [m]. The fit is ours; the paper does not say how outlines are obtained.

Steps of ``fit_circle``:

1. consensus (MSAC): circles through 64 random point triples; the one with the most support
   Σ_j w_j max(0, 1 − e_j²/τ²) (τ = ``inlier_threshold``, w_j the point weights; a count that favours
   tight fits) gives the first inliers |e_j| < τ. This drops stray points (a flickering taxel, a
   point of a neighbouring object). With a ``start`` circle (a tracked object's last fit) the points
   within ``start_window`` of it are the first inliers instead.
2. algebraic start (Kåsa): the least-squares solution of 2 c·p + (r² − ‖c‖²) = ‖p‖², r clipped to
   the prior's bounds (or the start circle).
3. geometric refinement, iteratively reweighted Gauss–Newton on
       Σ_j w_j ρ(e_j / σ̂) + ((r − r₀) / σ_r)²,  r ∈ [r_min, r_max]
   ρ Tukey's biweight, σ̂ = 1.4826 × median |e_j| (re-estimated each iteration, ≥ ``noise_floor``),
   r₀ ± σ_r the radius prior. Why a prior: the skin sees the side of an object that faces the arm,
   often an arc under 90°, whose radius is ill-conditioned (the data fix the sagitta r φ²/2 of a
   half-angle φ): the prior carries a short arc, the data outweigh it on a wide one. Why a
   redescending loss: on a short arc a stray point off the arc's ends has the leverage to bend the
   circle, and Huber's loss still follows it.
4. inliers again: |e_j| < min(τ, 3.5 σ̂), and not a point whose own leverage
   h_j = w_j ψ_j J_j Σ J_jᵀ / σ̂² exceeds max(0.3, 9/k) (ψ_j its biweight, Σ the covariance): a lone
   stray far along the circle would otherwise decide a short arc's radius alone. Steps 3–4 repeat
   from the refined circle while more than 2 % of the inliers change or such a point is among them
   (at most 4 fits).
5. curvature check, after every refinement: the circle must explain the inliers better than a
   straight line by more than ``min_curvature_evidence`` (RSS_line − RSS_circle in units of σ̂², a
   χ² with 1 dof): otherwise the side of the line the object lies on is unknown and there is no fit.
   Not with a start circle, which tells the side.

Uncertainty: the covariance Σ = (Σ_j w_j ψ_j J_jᵀJ_j / σ̂² + prior)⁻¹ of (c, r), σ̂² the inliers'
residual variance (≥ ``noise_floor``²); it does not include the prior's pull (a bias on short arcs).
``arc_span`` [rad] is 2π minus the largest angular gap between the inliers' bearings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

RANSAC_TRIALS = 64
RANSAC_SEED = 0  # fixed: the same points always give the same fit
MAX_ITERATIONS = 30
STEP_TOLERANCE = 1e-5  # m: 1/50 of the skin's proximity noise
MAX_CONDITION = 1e12  # an information matrix worse conditioned than this is singular
SETTLED = 0.02  # the inlier set is settled when at most this fraction of it changes in a refit
MAX_REFITS = 4
MAX_LEVERAGE = 0.3  # a point whose own leverage on (c, r) exceeds max(this, 3·3/k) is dropped (3 parameters)
INLIER_SCALES = 3.5  # an inlier of the refined circle is within this many σ̂
TUKEY_C = 4.685  # Tukey's biweight constant, in units of σ̂ (95 % efficiency on clean data)


class CircleFitError(ValueError):
    """Points or weights that cannot be fitted: wrong shape, NaN or inf, negative weights."""


@dataclass(frozen=True)
class RadiusPrior:
    """What is known of object radii before seeing them [m]: bounds and a nominal value r₀ ± σ_r."""

    minimum: float = 0.02
    maximum: float = 0.15
    nominal: float = 0.05
    spread: float = 0.03

    def __post_init__(self) -> None:
        if not (0.0 < self.minimum <= self.nominal <= self.maximum < np.inf and self.spread > 0.0):
            raise CircleFitError(f"radius prior: expected 0 < minimum <= nominal <= maximum < inf and spread > 0, "
                                 f"got {self}")


@dataclass(frozen=True)
class FitParams:
    """Settings of ``fit_circle`` [m unless stated]."""

    noise_floor: float = 0.0002  # least σ̂: exact data would make any bend significant
    inlier_threshold: float = 0.002  # |e| below it is an inlier of a consensus circle (and at most 3.5 σ̂)
    start_window: float = 0.008  # with a start circle, the points this close to it are the first inliers
    min_points: int = 5  # fewer inliers: no fit
    min_curvature_evidence: float = 25.0  # (RSS_line − RSS_circle) / σ̂², 5 σ
    prior: RadiusPrior = RadiusPrior()

    def __post_init__(self) -> None:
        for name in ("noise_floor", "inlier_threshold", "start_window", "min_curvature_evidence"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise CircleFitError(f"{name}: expected a finite value > 0, got {getattr(self, name)!r}")
        if self.min_points < 3:
            raise CircleFitError(f"min_points: expected an integer >= 3, got {self.min_points!r}")


@dataclass(frozen=True)
class CircleFit:
    """A fitted object outline: c [m], r [m] and their standard deviations [m]."""

    centre: np.ndarray  # (2,) m
    radius: float  # m
    centre_std: float  # m, along the worst direction
    radius_std: float  # m
    rms_residual: float  # m, over the inliers
    arc_span: float  # rad, angular extent of the inliers about the centre
    inliers: np.ndarray  # (k,) bool


def _checked(points: np.ndarray, weights: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise CircleFitError(f"points: expected shape (k, 2), got {points.shape}")
    if not np.isfinite(points).all():
        raise CircleFitError(f"points: {int((~np.isfinite(points)).any(axis=1).sum())} of {len(points)} not finite")
    weights = np.ones(len(points)) if weights is None else np.asarray(weights, dtype=float)
    if weights.shape != (len(points),) or not (np.isfinite(weights).all() and (weights >= 0.0).all()):
        raise CircleFitError(f"weights: expected {len(points)} finite values >= 0, got shape {weights.shape}")
    return points, weights


def circles_through(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Circumcircles of triangles (a, b, c) (m, 2) [m]: centres (m, 2), radii (m,) (inf when collinear)."""
    ab, ac = b - a, c - a
    det = 2.0 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])
    sq_ab, sq_ac = np.sum(ab * ab, axis=1), np.sum(ac * ac, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = np.stack([ac[:, 1] * sq_ab - ab[:, 1] * sq_ac, ab[:, 0] * sq_ac - ac[:, 0] * sq_ab],
                          axis=1) / det[:, None]
    radii = np.where(det != 0.0, np.linalg.norm(offset, axis=1), np.inf)
    return a + np.nan_to_num(offset), radii


def consensus(points: np.ndarray, weights: np.ndarray, params: FitParams) -> np.ndarray:
    """Inlier mask (k,) of the best-supported circle through three of the points (all points if none)."""
    k = len(points)
    rng = np.random.default_rng(RANSAC_SEED)
    triples = rng.integers(0, k, (RANSAC_TRIALS, 3))
    centres, radii = circles_through(points[triples[:, 0]], points[triples[:, 1]], points[triples[:, 2]])
    usable = (radii > 0.5 * params.prior.minimum) & (radii < 2.0 * params.prior.maximum)
    if not usable.any():
        return np.ones(k, dtype=bool)
    centres, radii = centres[usable], radii[usable]
    residual = np.linalg.norm(points[None, :, :] - centres[:, None, :], axis=2) - radii[:, None]
    support = np.clip(1.0 - np.square(residual / params.inlier_threshold), 0.0, None)
    return np.abs(residual[np.argmax(support @ weights)]) < params.inlier_threshold


def kasa_fit(points: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Algebraic circle (c [m], r [m]): weighted least squares of 2 c·p + (r² − ‖c‖²) = ‖p‖²;
    None if singular."""
    design = np.column_stack([2.0 * points, np.ones(len(points))])
    root = np.sqrt(weights)[:, None]
    solution, _, rank, _ = np.linalg.lstsq(design * root, np.sum(points**2, axis=1) * root[:, 0], rcond=None)
    if rank < 3:
        return None
    centre = solution[:2]
    squared = solution[2] + centre @ centre
    return (centre, float(np.sqrt(squared))) if squared > 0.0 else None


def starting_circle(points: np.ndarray, weights: np.ndarray, prior: RadiusPrior) -> tuple[np.ndarray, float]:
    """Kåsa's circle with its radius clipped to the prior's bounds, the centre kept on the same side of
    the points (along the points' principal normal when Kåsa is singular)."""
    mean = np.average(points, axis=0, weights=weights)
    algebraic = kasa_fit(points, weights)
    if algebraic is not None:
        centre, radius = algebraic
        if prior.minimum <= radius <= prior.maximum:
            return centre, radius
        direction = centre - mean
    else:
        direction = np.linalg.svd(points - mean, full_matrices=False)[2][-1]
    radius = float(np.clip(prior.nominal if algebraic is None else algebraic[1], prior.minimum, prior.maximum))
    return mean + direction / max(np.linalg.norm(direction), 1e-12) * radius, radius


def median(values: np.ndarray) -> float:
    """The median of a non-empty 1-D array, by partial sort (``np.median``'s overhead is 10× a fit step's)."""
    k = len(values)
    if k % 2:
        return float(np.partition(values, k // 2)[k // 2])
    low, high = np.partition(values, (k // 2 - 1, k // 2))[k // 2 - 1:k // 2 + 1]
    return 0.5 * float(low + high)


def robust_scale(residual: np.ndarray, floor: float) -> float:
    """σ̂ [m]: 1.4826 × the median absolute residual (the normal σ for clean data), at least ``floor``."""
    return max(floor, 1.4826 * median(np.abs(residual)))


def linearised(points: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """At (c_x, c_y, r) = x [m]: the residuals e_j [m] (k,) and their Jacobian J_j (k, 3)."""
    dx, dy = points[:, 0] - x[0], points[:, 1] - x[1]
    distance = np.maximum(np.hypot(dx, dy), 1e-12)
    jacobian = np.empty((len(points), 3))
    jacobian[:, 0] = -dx / distance
    jacobian[:, 1] = -dy / distance
    jacobian[:, 2] = -1.0
    return distance - x[2], jacobian


def biweight(residual: np.ndarray, scale: float) -> np.ndarray:
    """Tukey's weights ψ_j = (1 − (e_j / (c σ̂))²)² inside c σ̂, 0 outside."""
    return np.square(np.maximum(1.0 - np.square(residual / (TUKEY_C * scale)), 0.0))


def refine(points: np.ndarray, weights: np.ndarray, centre: np.ndarray, radius: float,
           params: FitParams) -> tuple[np.ndarray, float]:
    """Iteratively reweighted Gauss–Newton on Σ w_j ρ(e_j/σ̂) + ((r − r₀)/σ_r)², r kept in the prior's
    bounds (a step past one moves r onto it and the centre by the Newton step for that r):
    (c_x, c_y, r) [m] (3,) and σ̂ [m]."""
    prior = params.prior
    x = np.array([centre[0], centre[1], radius])
    for _ in range(MAX_ITERATIONS):
        residual, jacobian = linearised(points, x)
        scale = robust_scale(residual, params.noise_floor)
        w = weights * biweight(residual, scale)
        gradient = jacobian.T @ (w * residual) / scale**2
        gradient[2] += (x[2] - prior.nominal) / prior.spread**2
        hessian = information(jacobian, w, scale, prior)
        hessian.flat[::4] += 1e-9
        step = -np.linalg.solve(hessian, gradient)
        if not prior.minimum <= x[2] + step[2] <= prior.maximum:  # r on its bound: move the centre alone
            step[2] = min(max(x[2] + step[2], prior.minimum), prior.maximum) - x[2]
            step[:2] = -np.linalg.solve(hessian[:2, :2], gradient[:2] + hessian[:2, 2] * step[2])
        x = x + step
        if math.sqrt(float(step @ step)) < STEP_TOLERANCE:
            break
    return x, scale


def information(jacobian: np.ndarray, w: np.ndarray, scale: float, prior: RadiusPrior) -> np.ndarray:
    """Information matrix (3, 3) [1/m²] of (c_x, c_y, r): Σ w_j J_jᵀJ_j / σ̂² + the radius prior's."""
    matrix = (jacobian * w[:, None]).T @ jacobian / scale**2
    matrix[2, 2] += 1.0 / prior.spread**2
    return matrix


def inverse(information_matrix: np.ndarray) -> np.ndarray | None:
    """The covariance (3, 3) [m²] of an information matrix, or None when it is singular (the points all
    lie along one bearing from the centre: the circle is not determined)."""
    eigenvalues, vectors = np.linalg.eigh(information_matrix)  # symmetric: cond = λ_max / λ_min
    if not eigenvalues[0] > eigenvalues[-1] / MAX_CONDITION:
        return None
    return (vectors / eigenvalues) @ vectors.T


def arc_span(points: np.ndarray, centre: np.ndarray) -> float:
    """Angular extent [rad] of points about ``centre``: 2π minus the largest gap between their bearings."""
    bearings = np.sort(np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0]))
    gaps = np.diff(np.append(bearings, bearings[0] + 2.0 * np.pi))
    return float(2.0 * np.pi - gaps.max())


def residual_variance(weights: np.ndarray, residual: np.ndarray, noise_floor: float) -> float:
    """σ̂² [m²] = RSS_circle / (Σw − 3) of residuals e_j [m] with weights w_j, at least ``noise_floor``²."""
    return max(noise_floor**2, float(weights @ residual**2) / max(float(weights.sum()) - 3.0, 1.0))


def line_rss(points: np.ndarray, weights: np.ndarray) -> float:
    """RSS [m²] of the weighted points (k, 2) [m] about their best straight line: the smaller eigenvalue
    of their weighted scatter matrix [[a, b], [b, c]], (a + c)/2 − √(((a − c)/2)² + b²)."""
    offset = points - (weights @ points) / weights.sum()
    weighted = offset * weights[:, None]
    a, b, c = float(weighted[:, 0] @ offset[:, 0]), float(weighted[:, 0] @ offset[:, 1]), float(weighted[:, 1] @ offset[:, 1])
    return max(0.5 * (a + c) - math.hypot(0.5 * (a - c), b), 0.0)


def curvature_evidence(points: np.ndarray, weights: np.ndarray, residual: np.ndarray,
                       noise_floor: float) -> float:
    """How much better a circle with these residuals e_j [m] explains the weighted points (k, 2) [m]
    than their best straight line: (RSS_line − RSS_circle) / σ̂² (``residual_variance``)."""
    rss_circle = float(weights @ residual**2)
    return (line_rss(points, weights) - rss_circle) / residual_variance(weights, residual, noise_floor)


def first_inliers(points: np.ndarray, weights: np.ndarray, params: FitParams,
                  start: tuple[np.ndarray, float] | None) -> tuple[np.ndarray, tuple[np.ndarray, float]]:
    """The first inlier mask (k,) and the circle (c [m], r [m]) the refinement starts from: the
    consensus and Kåsa's circle, or the points within ``start_window`` of ``start`` and ``start``."""
    if start is None:
        inliers = consensus(points, weights, params) & (weights > 0.0)
        return inliers, starting_circle(points[inliers], weights[inliers], params.prior)
    centre, radius = np.asarray(start[0], dtype=float), float(start[1])
    inliers = (np.abs(np.linalg.norm(points - centre, axis=1) - radius) < params.start_window) & (weights > 0.0)
    return inliers, (centre, float(np.clip(radius, params.prior.minimum, params.prior.maximum)))


def fit_circle(points: np.ndarray, weights: np.ndarray | None = None, params: FitParams = FitParams(),
               start: tuple[np.ndarray, float] | None = None) -> CircleFit | None:
    """The outline (centre, radius) [m] of the points (k, 2) [m], each with weight w_j >= 0 (default 1);
    None when fewer than ``min_points`` inliers remain, they do not bend enough to tell the side
    (checked after every refinement: a straight surface is given up at once), or they do not
    determine the circle.
    ``start``: a circle (c [m], r [m]) known to be near, e.g. the previous fit of a tracked object: the
    points within ``start_window`` of it are the first inliers and the refinement starts from it
    (no consensus, no algebraic start, no curvature check: the start tells the side, and a flat
    arc is fitted on the prior). Raises CircleFitError on points or weights that are not
    finite or of the wrong shape."""
    points, weights = _checked(points, weights)
    if np.count_nonzero(weights) < params.min_points:
        return None
    inliers, (centre, radius) = first_inliers(points, weights, params, start)
    for _ in range(MAX_REFITS):  # refit on the inliers of the refined circle while they change
        used = inliers
        if used.sum() < params.min_points:
            return None
        x, scale = refine(points[used], weights[used], centre, radius, params)
        centre, radius = x[:2], float(x[2])
        residual, jacobian = linearised(points, x)
        variance = residual_variance(weights[used], residual[used], params.noise_floor)
        if start is None and curvature_evidence(points[used], weights[used], residual[used],
                                                params.noise_floor) < params.min_curvature_evidence:
            return None
        w = weights * biweight(residual, scale)
        covariance = inverse(information(jacobian[used], w[used], scale, params.prior))
        if covariance is None:
            return None
        leverage = w * np.sum((jacobian @ covariance) * jacobian, axis=1) / scale**2
        pinning = leverage >= max(MAX_LEVERAGE, 9.0 / used.sum())
        inliers = (np.abs(residual) < min(params.inlier_threshold, INLIER_SCALES * scale)) & (weights > 0.0) & ~pinning
        if not (used & pinning).any() and np.count_nonzero(inliers != used) <= SETTLED * used.sum():
            break
    sigma = float(np.sqrt(variance))
    covariance = inverse(information(jacobian[used], weights[used] * biweight(residual[used], sigma), sigma,
                                     params.prior))
    if covariance is None:
        return None
    return CircleFit(centre=centre, radius=radius,
                     centre_std=float(np.sqrt(np.linalg.eigvalsh(covariance[:2, :2])[-1])),
                     radius_std=float(np.sqrt(covariance[2, 2])),
                     rms_residual=float(np.sqrt(weights[used] @ residual[used] ** 2 / weights[used].sum())),
                     arc_span=arc_span(points[used], centre), inliers=used)
