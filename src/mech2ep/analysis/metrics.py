"""How good a prediction is, the paper's way: MAE beside the mean predictor's, activation maps.

Voltages are normalised (rest 0, plateau 1); times in ms; positions in mm. Frames without a
prediction (NaN, the first ``window − 1``) are left out of every number.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: A frame shows a wave when at least this fraction of the tissue is above 0.5.
WAVE_FRACTION = 0.05


def activation_times(
    voltage: NDArray[np.floating], time: NDArray[np.floating], threshold: float = 0.5
) -> NDArray[np.float64]:
    """First upward crossing of ``threshold`` per point, ms (linear between frames; NaN where
    it never crosses, or where it starts above it).

    Parameters
    ----------
    voltage : (T, N) normalised voltage (NaN frames are skipped)
    time : (T,) frame times, ms
    """
    from mech2ep.sim.ep import ActivationTimes

    v = np.asarray(voltage, dtype=np.float64)
    t = np.asarray(time, dtype=np.float64)
    keep = np.isfinite(v).all(axis=1)
    observer = ActivationTimes(v.shape[1], threshold)  # the simulator's own rule, frame by frame
    for time_ms, frame in zip(t[keep], v[keep], strict=True):
        observer(float(time_ms), frame)
    return observer.times


@dataclass(frozen=True)
class SimulationScore:
    """The numbers of one simulation (voltages normalised; ms; mm).

    Attributes
    ----------
    mae : mean |prediction − truth| over every predicted frame and point
    mae_mean : the same for predicting the training mean everywhere (the baseline)
    mae_wave, mae_mean_wave : the same over the frames where the true wave is present
        (≥ 5 % of the tissue above 0.5); NaN if there is none
    frames, wave_frames : predicted frames, and those of them with a wave
    activation_correlation : Pearson correlation of the activation times of truth and
        prediction over the points both activate (NaN with fewer than 10 such points)
    activation_rms_ms : RMS difference of those activation times, ms
    activated_truth, activated_both : fractions of the points activated in the truth, and
        in both
    origin_distance_mm : distance between the earliest-activated points of truth and
        prediction (focal origin), mm
    per_frame_mae : MAE of each predicted frame
    """

    mae: float
    mae_mean: float
    mae_wave: float
    mae_mean_wave: float
    frames: int
    wave_frames: int
    activation_correlation: float
    activation_rms_ms: float
    activated_truth: float
    activated_both: float
    origin_distance_mm: float
    per_frame_mae: tuple[float, ...]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready (NaN as None)."""
        return {k: _json(v) for k, v in asdict(self).items()}


def _json(value: Any) -> Any:
    if isinstance(value, tuple | list):
        return [_json(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def score_simulation(
    truth: NDArray[np.floating],
    prediction: NDArray[np.floating],
    time: NDArray[np.floating],
    positions: NDArray[np.floating],
    mean_value: float,
    threshold: float = 0.5,
) -> SimulationScore:
    """Score a prediction against the truth of one simulation.

    Parameters
    ----------
    truth, prediction : (T, N) normalised voltage (prediction NaN on unpredicted frames)
    time : (T,) ms
    positions : (N, 3) reference positions of the points, mm (for the focal origin)
    mean_value : the training data's mean voltage (the mean predictor)
    threshold : activation threshold
    """
    y = np.asarray(truth, dtype=np.float64)
    p = np.asarray(prediction, dtype=np.float64)
    if y.shape != p.shape or y.ndim != 2:
        raise ValueError(f"truth {y.shape} and prediction {p.shape}: need the same (T, N)")
    predicted = np.isfinite(p).all(axis=1)
    if not predicted.any():
        raise ValueError("the prediction has no predicted frame")
    y_p, p_p = y[predicted], p[predicted]
    per_frame = np.abs(p_p - y_p).mean(axis=1)
    base_frame = np.abs(mean_value - y_p).mean(axis=1)
    wave = (y_p >= threshold).mean(axis=1) >= WAVE_FRACTION
    t = np.asarray(time, dtype=np.float64)
    # activation over the predicted frames only, so both maps see the same frames
    act_y = activation_times(y_p, t[predicted], threshold)
    act_p = activation_times(p_p, t[predicted], threshold)
    both = np.isfinite(act_y) & np.isfinite(act_p)
    corr = rms = distance = float("nan")
    if both.sum() >= 10:
        a, b = act_y[both], act_p[both]
        if a.std() > 0 and b.std() > 0:
            corr = float(np.corrcoef(a, b)[0, 1])
        rms = float(np.sqrt(np.mean((a - b) ** 2)))
    if np.isfinite(act_y).any() and np.isfinite(act_p).any():
        x = np.asarray(positions, dtype=np.float64)
        origin_y = x[int(np.nanargmin(act_y))]
        origin_p = x[int(np.nanargmin(act_p))]
        distance = float(np.linalg.norm(origin_y - origin_p))
    return SimulationScore(
        mae=float(per_frame.mean()),
        mae_mean=float(base_frame.mean()),
        mae_wave=float(per_frame[wave].mean()) if wave.any() else float("nan"),
        mae_mean_wave=float(base_frame[wave].mean()) if wave.any() else float("nan"),
        frames=int(predicted.sum()),
        wave_frames=int(wave.sum()),
        activation_correlation=corr,
        activation_rms_ms=rms,
        activated_truth=float(np.isfinite(act_y).mean()),
        activated_both=float(both.mean()),
        origin_distance_mm=distance,
        per_frame_mae=tuple(float(m) for m in per_frame),
    )


def aggregate(rows: list[dict[str, Any]], keys: tuple[str, ...]) -> list[dict[str, Any]]:
    """Mean scores per group of ``keys`` (e.g. model, protocol, scar), each with its count.

    ``rows``: one mapping per simulation holding the keys and the numeric scores.
    """
    numeric = (
        "mae",
        "mae_mean",
        "mae_wave",
        "mae_mean_wave",
        "activation_correlation",
        "activation_rms_ms",
        "origin_distance_mm",
    )
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[k] for k in keys), []).append(row)
    out = []
    for group, members in sorted(groups.items(), key=lambda item: [str(v) for v in item[0]]):
        summary: dict[str, Any] = dict(zip(keys, group, strict=True))
        summary["n"] = len(members)
        for name in numeric:
            values = [m[name] for m in members if m.get(name) is not None]
            values = [v for v in values if np.isfinite(v)]
            summary[name] = float(np.mean(values)) if values else None
        if summary["mae"] is not None and summary["mae_mean"]:
            summary["ratio_to_mean"] = summary["mae"] / summary["mae_mean"]
        out.append(summary)
    return out
