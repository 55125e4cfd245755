"""How good a prediction is, the paper's way: MAE beside the mean predictor's, activation maps.

Voltages are normalised (rest 0, plateau 1); times in ms; positions in mm. Frames without a
prediction (NaN, the first ``window − 1``) are left out of every number.

Activation maps are compared **per beat**: paced runs hold several beats (S1 every 500–1300 ms
over 2600 ms), and a point's first upstroke alone mixes them wherever the prediction stays just
below threshold in one beat. The beats are read from the truth: its upstrokes come in bursts,
one per wave through the heart, separated by quiet gaps longer than :data:`BEAT_GAP_MS`; each
beat's window runs from the middle of the gap before it to the middle of the gap after it, and
in each window the truth's and the prediction's first upstroke per point are that beat's maps.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.analysis.activation import activation_times
from mech2ep.analysis.dynamics import excited_regions, neighbour_pairs, temporal_change
from mech2ep.analysis.filaments import filaments
from mech2ep.errors import Mech2epError

#: A frame shows a wave when at least this fraction of the tissue is above 0.5.
WAVE_FRACTION = 0.05
#: Upstrokes of the truth further apart than this (ms, with none between) belong to two beats.
BEAT_GAP_MS = 100.0
#: The focal origin of an activation map: the median position of its earliest-activated points,
#: this fraction of those it activates (at least ORIGIN_POINTS); a few spurious early crossings
#: of a predicted voltage must not move it across the heart.
ORIGIN_FRACTION = 0.01
ORIGIN_POINTS = 5
#: A beat is scored when the truth activates at least this fraction of the points in it and it
#: starts after the first predicted frame interval (so no upstroke of it is hidden).
BEAT_COVERAGE = 0.5


def upstrokes(
    voltage: NDArray[np.floating], time: NDArray[np.floating], threshold: float = 0.5
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Every upward crossing of ``threshold``: (point index, time ms) pairs, sorted by time,
    linear between frames (the rule of :class:`~mech2ep.activation.ActivationTimes`: below,
    then at or above). ``voltage`` (T, N), ``time`` (T,) ms."""
    v = np.asarray(voltage, dtype=np.float64)
    t = np.asarray(time, dtype=np.float64)
    frame, point = np.nonzero((v[:-1] < threshold) & (v[1:] >= threshold))
    before, after = v[frame, point], v[frame + 1, point]
    when = t[frame] + (threshold - before) / (after - before) * (t[frame + 1] - t[frame])
    order = np.argsort(when, kind="stable")
    return point[order].astype(np.int64), when[order]


def beat_windows(
    voltage: NDArray[np.floating], time: NDArray[np.floating], threshold: float = 0.5
) -> list[tuple[float, float, bool]]:
    """The beats of a (true) voltage: (start ms, end ms, scored) per beat, in time order.

    Bursts of upstrokes separated by more than :data:`BEAT_GAP_MS` are beats; each window ends
    halfway through the gap to the next (the first starts at −inf, the last ends at +inf).
    ``scored``: the beat activates ≥ :data:`BEAT_COVERAGE` of the points and its first
    upstroke lies after the first frame interval.
    """
    v = np.asarray(voltage, dtype=np.float64)
    t = np.asarray(time, dtype=np.float64)
    point, when = upstrokes(v, t, threshold)
    if len(when) == 0:
        return []
    cut = np.flatnonzero(np.diff(when) > BEAT_GAP_MS)
    firsts = np.concatenate([[0], cut + 1])
    lasts = np.concatenate([cut, [len(when) - 1]])
    bounds = [-np.inf, *((when[cut] + when[cut + 1]) / 2), np.inf]
    beats = []
    for k, (i, j) in enumerate(zip(firsts, lasts, strict=True)):
        coverage = len(np.unique(point[i : j + 1])) / v.shape[1]
        late_enough = len(t) < 2 or when[i] > t[1]
        beats.append(
            (
                float(bounds[k]),
                float(bounds[k + 1]),
                bool(coverage >= BEAT_COVERAGE and late_enough),
            )
        )
    return beats


def beat_activation(
    voltage: NDArray[np.floating],
    time: NDArray[np.floating],
    start: float,
    end: float,
    threshold: float = 0.5,
) -> NDArray[np.float64]:
    """First upstroke per point in [start, end) ms (NaN where none): one beat's map."""
    point, when = upstrokes(voltage, time, threshold)
    inside = (when >= start) & (when < end)
    times = np.full(np.asarray(voltage).shape[1], np.nan)
    # sorted by time, so each point's first occurrence is its earliest upstroke
    points, first = np.unique(point[inside], return_index=True)
    times[points] = when[inside][first]
    return times


def beat_maps(
    truth: NDArray[np.floating],
    prediction: NDArray[np.floating],
    time: NDArray[np.floating],
    threshold: float = 0.5,
) -> list[tuple[float, float, NDArray[np.float64], NDArray[np.float64]]]:
    """(start ms, end ms, true map, predicted map) of each scored beat of the truth (all its
    beats if none qualifies); frames must all be predicted (no NaN)."""
    beats = beat_windows(truth, time, threshold)
    chosen = [b for b in beats if b[2]] or beats
    return [
        (
            start,
            end,
            beat_activation(truth, time, start, end, threshold),
            beat_activation(prediction, time, start, end, threshold),
        )
        for start, end, _ in chosen
    ]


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
        prediction over the points both activate in a beat, averaged over the scored beats
        (:func:`beat_maps`; NaN with no beat of 10 such points)
    activation_rms_ms : RMS difference of those activation times, ms, averaged over beats
    origin_distance_mm : distance between the focal origins (:func:`focal_origin`) of truth
        and prediction in a beat, mm, averaged over beats
    beats : beats scored
    regions_truth, regions_pred : mean number of separate excited regions over the wave
        frames (:func:`~mech2ep.analysis.dynamics.excited_regions`); NaN without wave frames
    regions_difference : mean |regions_pred − regions_truth| over the wave frames
    temporal_ratio : the prediction's mean frame-to-frame change over the truth's
        (:func:`~mech2ep.analysis.dynamics.temporal_change`; 1: as lively as the truth)
    filaments_truth, filaments_pred : mean number of scroll-wave filaments per frame
        (:func:`~mech2ep.analysis.filaments.filaments`, over the predicted frames that have a
        phase); NaN if the points are not on a lattice or too few frames are predicted
    filaments_difference : mean |filaments_pred − filaments_truth| over those frames
    activated_truth, activated_both : fractions of the points ever activated (first
        upstroke) in the truth, and in both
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
    origin_distance_mm: float
    beats: int
    regions_truth: float
    regions_pred: float
    regions_difference: float
    temporal_ratio: float
    filaments_truth: float
    filaments_pred: float
    filaments_difference: float
    activated_truth: float
    activated_both: float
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
    x = np.asarray(positions, dtype=np.float64)
    per_beat = [_compare_maps(a, b, x) for *_, a, b in beat_maps(y_p, p_p, t[predicted], threshold)]
    scored = [c for c in per_beat if c is not None]
    pairs = neighbour_pairs(x)
    regions_y = excited_regions(y_p[wave], pairs, threshold).astype(np.float64)
    regions_p = excited_regions(p_p[wave], pairs, threshold).astype(np.float64)
    change_y = temporal_change(y_p)
    corr, rms, distance = (_finite_mean([c[k] for c in scored]) for k in range(3))
    filaments_y, filaments_p = _filament_counts(y_p, p_p, t[predicted], x)
    return SimulationScore(
        mae=float(per_frame.mean()),
        mae_mean=float(base_frame.mean()),
        mae_wave=float(per_frame[wave].mean()) if wave.any() else float("nan"),
        mae_mean_wave=float(base_frame[wave].mean()) if wave.any() else float("nan"),
        frames=int(predicted.sum()),
        wave_frames=int(wave.sum()),
        activation_correlation=corr,
        activation_rms_ms=rms,
        beats=len(scored),
        regions_truth=float(regions_y.mean()) if wave.any() else float("nan"),
        regions_pred=float(regions_p.mean()) if wave.any() else float("nan"),
        regions_difference=float(np.abs(regions_p - regions_y).mean())
        if wave.any()
        else float("nan"),
        temporal_ratio=temporal_change(p_p) / change_y if change_y > 0 else float("nan"),
        filaments_truth=_finite_mean(list(filaments_y)),
        filaments_pred=_finite_mean(list(filaments_p)),
        filaments_difference=_finite_mean(list(np.abs(filaments_p - filaments_y))),
        activated_truth=float(np.isfinite(act_y).mean()),
        activated_both=float(both.mean()),
        origin_distance_mm=distance,
        per_frame_mae=tuple(float(m) for m in per_frame),
    )


def _finite_mean(values: list[float]) -> float:
    """Mean of the finite values (NaN if none)."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def _compare_maps(
    truth: NDArray[np.float64], guess: NDArray[np.float64], positions: NDArray[np.float64]
) -> tuple[float, float, float] | None:
    """(correlation, RMS difference ms, distance between the focal origins mm, see
    :func:`focal_origin`) of two activation maps over the points both activate; None with
    fewer than 10 such points."""
    both = np.isfinite(truth) & np.isfinite(guess)
    if both.sum() < 10:
        return None
    a, b = truth[both], guess[both]
    corr = float(np.corrcoef(a, b)[0, 1]) if a.std() > 0 and b.std() > 0 else float("nan")
    rms = float(np.sqrt(np.mean((a - b) ** 2)))
    distance = np.linalg.norm(focal_origin(truth, positions) - focal_origin(guess, positions))
    return corr, rms, float(distance)


def focal_origin(activation: NDArray[np.float64], positions: NDArray[np.float64]) -> NDArray:
    """Where a map's activation starts, mm: the median position (per axis) of its earliest
    :data:`ORIGIN_FRACTION` of activated points (at least :data:`ORIGIN_POINTS`)."""
    activated = np.flatnonzero(np.isfinite(activation))
    k = max(ORIGIN_POINTS, round(ORIGIN_FRACTION * len(activated)))
    earliest = activated[np.argsort(activation[activated], kind="stable")[:k]]
    return np.asarray(np.median(positions[earliest], axis=0))


def _filament_counts(
    truth: NDArray[np.float64],
    prediction: NDArray[np.float64],
    time: NDArray[np.float64],
    positions: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Filaments per frame of truth and prediction (consecutive predicted frames); empty
    arrays where they cannot be counted (points off a lattice, too few frames)."""
    empty = np.zeros(0)
    if len(time) < 3:
        return empty, empty
    dt = float(np.median(np.diff(time)))
    try:
        _, counts_y, _ = filaments(positions, truth, dt)
        _, counts_p, _ = filaments(positions, prediction, dt)
    except Mech2epError:
        return empty, empty
    return counts_y.astype(np.float64), counts_p.astype(np.float64)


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
        "regions_truth",
        "regions_pred",
        "regions_difference",
        "temporal_ratio",
        "filaments_truth",
        "filaments_pred",
        "filaments_difference",
        "std_coverage_90",  # with an uncertainty (mech2ep.analysis.calibration)
        "std_frame_spearman",
        "std_mean_std",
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
