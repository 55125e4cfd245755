"""Is a predicted uncertainty honest? Coverage, reliability and rank correlation (issue 35).

A model with the ``gaussian`` head (:mod:`mech2ep.nn.heads`) predicts, per point and frame, a
mean voltage μ and a standard deviation σ. Read as a Gaussian, the central interval
μ ± z_p σ (z_p the standard normal's (1 + p)/2 quantile) should hold the truth with
probability p. Measured here on held-out data:

* :func:`coverage` — the fraction of points and frames whose truth lies in the interval of
  level p (goal for p = 0.9: 0.85–0.95);
* :func:`reliability` — that fraction at levels 0.1 … 0.9, 0.95, 0.99 (a reliability diagram:
  on the diagonal when calibrated);
* :func:`frame_rank_correlation` — Spearman's ρ between each frame's mean σ and its MAE: does
  the model know which frames it gets wrong (goal ≥ 0.5);
* :func:`std_scale` — the factor s that makes σ·s cover exactly p on a calibration set (the
  one number calibration fits, on validation data only).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "LEVELS",
    "CalibrationScore",
    "calibration_score",
    "coverage",
    "frame_rank_correlation",
    "reliability",
    "std_scale",
    "z_of",
]

#: The interval levels of a reliability diagram.
LEVELS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99)


def z_of(level: float) -> float:
    """The half-width, in standard deviations, of the central interval holding ``level`` of
    a Gaussian (1.645 for 0.9)."""
    from scipy.stats import norm

    if not 0 < level < 1:
        raise ValueError(f"interval level {level}: need 0 < level < 1")
    return float(norm.ppf(0.5 + level / 2))


def _pairs(
    truth: NDArray[np.floating], mean: NDArray[np.floating], std: NDArray[np.floating]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """|error| and σ at the points and frames where all three are finite (flattened)."""
    y, m, s = (np.asarray(a, dtype=np.float64) for a in (truth, mean, std))
    if not y.shape == m.shape == s.shape:
        raise ValueError(f"truth {y.shape}, mean {m.shape} and std {s.shape} differ")
    keep = np.isfinite(y) & np.isfinite(m) & np.isfinite(s)
    if not keep.any():
        raise ValueError("no point with a finite truth, mean and standard deviation")
    if (s[keep] < 0).any():
        raise ValueError("negative standard deviations")
    return np.abs(m[keep] - y[keep]), s[keep]


def _within(error: NDArray[np.float64], sigma: NDArray[np.float64], level: float) -> float:
    """The fraction of the points whose |error| is at most z(level)·σ."""
    return float(np.mean(error <= z_of(level) * sigma))


def coverage(
    truth: NDArray[np.floating],
    mean: NDArray[np.floating],
    std: NDArray[np.floating],
    level: float = 0.9,
) -> float:
    """The fraction of (finite) points whose truth lies within mean ± z(level)·std."""
    return _within(*_pairs(truth, mean, std), level)


def reliability(
    truth: NDArray[np.floating],
    mean: NDArray[np.floating],
    std: NDArray[np.floating],
    levels: tuple[float, ...] = LEVELS,
) -> list[tuple[float, float]]:
    """(level, observed coverage) at each of ``levels``."""
    error, sigma = _pairs(truth, mean, std)
    return [(p, _within(error, sigma, p)) for p in levels]


def std_scale(
    truth: NDArray[np.floating],
    mean: NDArray[np.floating],
    std: NDArray[np.floating],
    level: float = 0.9,
) -> float:
    """The factor s for which mean ± z(level)·s·std covers exactly ``level`` of the points:
    the ``level`` quantile of |error| / std over z(level)."""
    error, sigma = _pairs(truth, mean, std)
    ratio = error / np.maximum(sigma, 1e-12)
    return float(np.quantile(ratio, level) / z_of(level))


def frame_rank_correlation(
    truth: NDArray[np.floating], mean: NDArray[np.floating], std: NDArray[np.floating]
) -> float:
    """Spearman's ρ between the frames' mean σ and their MAE, over the frames predicted
    (T, N arrays; frames with a NaN prediction left out); NaN with fewer than 3 frames or a
    constant column."""
    from scipy.stats import spearmanr

    y, m, s = (np.asarray(a, dtype=np.float64) for a in (truth, mean, std))
    frames = np.isfinite(m).all(axis=1) & np.isfinite(s).all(axis=1)
    if frames.sum() < 3:
        return float("nan")
    mae = np.abs(m[frames] - y[frames]).mean(axis=1)
    sigma = s[frames].mean(axis=1)
    if np.ptp(mae) == 0 or np.ptp(sigma) == 0:
        return float("nan")
    return float(spearmanr(sigma, mae).statistic)


@dataclass(frozen=True)
class CalibrationScore:
    """The calibration figures of one prediction (see the module docstring).

    Attributes
    ----------
    coverage_90 : fraction within the 90 % interval
    reliability : (level, observed coverage) pairs
    frame_spearman : ρ(frame mean σ, frame MAE)
    point_spearman : ρ(σ, |error|) over (a seeded sample of at most 200,000) points
    mean_std : mean σ
    mae : mean |error| over the same points
    """

    coverage_90: float
    reliability: tuple[tuple[float, float], ...]
    frame_spearman: float
    point_spearman: float
    mean_std: float
    mae: float

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["reliability"] = [list(pair) for pair in self.reliability]
        return {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                for k, v in out.items()}  # fmt: skip


def calibration_score(
    truth: NDArray[np.floating], mean: NDArray[np.floating], std: NDArray[np.floating]
) -> CalibrationScore:
    """Every figure of :class:`CalibrationScore` for (T, N) truth, mean and std."""
    from scipy.stats import spearmanr

    error, sigma = _pairs(truth, mean, std)
    rng = np.random.default_rng(0)
    pick = rng.choice(len(error), size=min(len(error), 200_000), replace=False)
    rho = (
        float(spearmanr(sigma[pick], error[pick]).statistic)
        if np.ptp(sigma[pick]) > 0 and np.ptp(error[pick]) > 0
        else float("nan")
    )
    return CalibrationScore(
        coverage_90=_within(error, sigma, 0.9),
        reliability=tuple((p, _within(error, sigma, p)) for p in LEVELS),
        frame_spearman=frame_rank_correlation(truth, mean, std),
        point_spearman=rho,
        mean_std=float(sigma.mean()),
        mae=float(error.mean()),
    )
