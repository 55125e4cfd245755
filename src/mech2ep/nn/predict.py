"""Prediction to a store: a trained model + motion → ``PRED.zarr`` (a simulation store + the
predicted voltage).

``predict_to_store(model, input, out)`` reads and checks the motion (``mech2ep.nn.inputs``),
predicts the voltage of every frame from the window of frames ending there, and writes a
simulation store (the format of ``mech2ep.data.store``) with one extra array:

| array | shape | dtype | meaning |
|---|---|---|---|
| frames/voltage_pred | (T, N) | f32 | predicted normalised voltage; NaN before frame window − 1 |
| frames/voltage_std | (T, N) | f32 | its standard deviation (``uncertainty``, gaussian head) |

so every reader of stores (``mech2ep export``, ``open_store``) reads a prediction too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mech2ep import __version__
from mech2ep.data.observation import Observation
from mech2ep.data.pose import Pose, align_points, check_align
from mech2ep.data.schema import DESCRIBING, SCHEMA_VERSION, read_attrs
from mech2ep.data.store import StoreWriter
from mech2ep.errors import Mech2epError
from mech2ep.nn.inputs import Motion, check_frames, read_motion
from mech2ep.progress import Progress

__all__ = ["PredictionResult", "predict_to_store"]


class PredictionResult:
    """What ``predict_to_store`` wrote: the path and a few numbers for a summary line."""

    def __init__(
        self,
        path: Path,
        n_frames: int,
        n_points: int,
        wall_s: float,
        mae: float | None,
        predicted: int,
        alignment: Pose | None = None,
    ) -> None:
        self.path = path
        self.n_frames = n_frames
        self.predicted = predicted  # frames with a prediction (from frame window − 1 on)
        self.n_points = n_points
        self.wall_s = wall_s
        self.mae = mae
        self.alignment = alignment  # the pose predicted in (data.pose); None: --align none


def predict_to_store(
    model_path: str | Path,
    input_path: str | Path,
    out_path: str | Path,
    *,
    device: str = "cpu",
    batch_size: int = 4,
    overwrite: bool = False,
    progress: Progress | None = None,
    align: str = "auto",
    points: str | Path | None = None,
    uncertainty: bool = False,
) -> Path:
    """Predict the voltage of a motion with a checkpoint and write it as ``out_path`` (a store).

    Parameters
    ----------
    model_path : a checkpoint (``model init`` or training, e.g. ``RUN/best.pt``)
    input_path : the motion: a simulation store with positions, an ``.npz`` with
        ``positions`` (T, N, 3) mm and optionally ``time`` (T,) ms, a directory of ``.vtu``
        files or a ``.pvd`` (see ``mech2ep.nn.inputs.read_motion``)
    out_path : the prediction store to write (``*.zarr``)
    device : torch device, ``cpu`` or ``cuda``
    batch_size : windows per network call
    overwrite : replace an existing ``out_path`` once the new store is complete
    progress : ``progress(done, total)`` as frames are predicted (see
        :meth:`~mech2ep.nn.model.Mech2epModel.predict`); None: quiet
    align : ``"auto"``: estimate the heart's pose from frame 0 and predict from the motion
        turned into the training frame (:func:`mech2ep.data.pose.align_points`; the voltage
        belongs to the same points, so nothing is mapped back but the points' identity);
        ``"none"``: predict from the motion as given
    points : predict at these points instead of the tracked ones (a mesh or an ``.npz``
        with ``points`` (M, 3), :func:`~mech2ep.nn.inputs.read_points`), given at rest in the
        motion's coordinates; they follow the tracked points' motion
        (:mod:`mech2ep.data.query`). Needs a model with a mask channel (trained with imaging
        augmentation). The store's points are then these points: their positions per frame
        are the followed ones, their voltage unknown (NaN)
    uncertainty : also write ``frames/voltage_std``, the predicted standard deviation (a
        model trained with the gaussian_nll loss; calibrated by its ``std_scale``)

    Returns
    -------
    Path
        ``out_path``.

    The store holds

    * ``reference/*``: the input store's reference arrays; for foreign motion (NPZ, VTU, PVD)
      ``positions`` = frame 0, ``fiber`` and ``sheet`` zeros (unknown), ``scar`` False and
      ``region`` 255 (unknown);
    * ``frames/time``: the input's times, ms; when it has none, 0, 1, 2, … with the attribute
      ``time_is_frame_index`` True;
    * ``frames/positions``: the input's positions, mm;
    * ``frames/voltage``: the input store's voltage (ground truth); for foreign motion NaN in
      every frame (attribute ``ground_truth`` False, as for an input store whose voltage is
      not finite everywhere, e.g. an earlier prediction of foreign motion);
    * ``frames/voltage_pred``: the prediction, float32, NaN before frame ``window − 1``;
    * attributes (the prediction kind of the store's attribute schema,
      :mod:`mech2ep.data.schema`): ``schema``, ``kind`` = ``"prediction"``, ``model``
      (checkpoint path), ``model_config``, ``model_epoch``, ``input`` (what was read),
      ``version``, ``predict_wall_s`` (load, read, predict and write), ``wall_s`` (writing),
      ``alignment`` (:meth:`~mech2ep.data.pose.Pose.as_attrs`: mode, rotation, translation
      mm, evidence, warnings; the stored positions stay the input's),
      ``ground_truth``, and with ground truth ``mae``: the mean absolute error of
      ``voltage_pred`` against ``voltage`` over the predicted frames. What an input store
      simulated (:data:`~mech2ep.data.schema.DESCRIBING`: ``simulator``, ``scenario``,
      ``config``, ``seed``) is copied, its other attributes kept under ``input_attrs``.

    The store is written under a temporary name and renamed when complete: an interrupted or
    failed run leaves no partial store and any old ``out_path`` as it was.

    Raises
    ------
    Mech2epError
        If ``out_path`` exists without ``overwrite`` (or is the input itself), the checkpoint
        cannot be read, the input is not usable motion, or the device is not available.
    """
    return predict(
        model_path,
        input_path,
        out_path,
        device=device,
        batch_size=batch_size,
        overwrite=overwrite,
        progress=progress,
        align=align,
        points=points,
        uncertainty=uncertainty,
    ).path


def predict(
    model_path: str | Path,
    input_path: str | Path,
    out_path: str | Path,
    *,
    device: str = "cpu",
    batch_size: int = 4,
    overwrite: bool = False,
    progress: Progress | None = None,
    backend: str = "auto",
    align: str = "auto",
    points: str | Path | None = None,
    uncertainty: bool = False,
) -> PredictionResult:
    """``predict_to_store`` returning the summary numbers as well (for the CLI); ``backend``
    ``"sparse"``, ``"dense"`` (:attr:`~mech2ep.nn.model.Mech2epModel.backend`) or ``"auto"``
    (:func:`~mech2ep.nn.model.resolve_backend`: dense on the CPU)."""
    started = time.perf_counter()
    out = Path(out_path)
    mode = check_align(align, "align")
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise Mech2epError(f"batch size {batch_size!r}: must be a whole number ≥ 1")
    if out.exists() and not overwrite:
        raise Mech2epError(f"{out} exists; choose another --out or pass --overwrite")
    if (
        "://" not in str(input_path)
        and out.exists()
        and out.resolve() == Path(input_path).resolve()
    ):
        raise Mech2epError(f"{out}: the output would replace the input; choose another --out")

    # The motion first: its checks need no torch, so a bad input is reported in a moment.
    motion = read_motion(input_path, min_frames=2)
    if motion.attrs is not None:  # a store of a newer schema, or a broken one: one line
        read_attrs(motion.attrs, str(input_path))
    query = None
    if points is not None:
        motion, query = _at_points(motion, points)

    from mech2ep.nn.checkpoint import model_from_checkpoint, read_checkpoint
    from mech2ep.nn.distributed import device_from_name
    from mech2ep.nn.model import resolve_backend

    torch_device = device_from_name(device, auto=False)
    payload = read_checkpoint(model_path)
    try:
        model = model_from_checkpoint(payload)
    except Exception as exc:  # a checkpoint whose config or weights do not fit the network
        raise Mech2epError(
            f"{model_path}: the checkpoint's model cannot be built ({_first_line(exc)})"
        ) from None
    model = model.to(torch_device)
    model.backend = resolve_backend(backend, torch_device)
    window = model.config.window
    check_frames(motion, input_path, window)

    if model.config.rate and motion.time is None:
        raise Mech2epError(
            f"{input_path}: no frame times, and {model_path} takes displacement rates; give "
            "motion with times (a store, an .npz with time (T,) ms, or a .pvd)"
        )
    if query is not None and not model.config.mask_channel:
        raise Mech2epError(
            f"{model_path}: this model predicts at the tracked points only (no mask channel); "
            "--points needs a model trained with imaging augmentation (docs/imaging.md)"
        )
    if uncertainty and not model.has_uncertainty:
        raise Mech2epError(
            f"{model_path}: this model predicts no uncertainty (its head is "
            f"{model.network.head_kind.name}); --uncertainty needs a model trained with the "
            "gaussian_nll loss (docs/imaging.md, Confidence)"
        )
    observation = query.observation if query is not None else motion.observation()
    pose = align_points(observation.points[0], mode)
    aligned_observation = pose.apply_observation(observation)
    voltage_std = None
    if uncertainty:
        voltage_pred, voltage_std = model.predict_uncertainty(
            aligned_observation, batch_size=batch_size, progress=progress
        )
    else:
        voltage_pred = model.predict_observation(
            aligned_observation, batch_size=batch_size, progress=progress
        )

    n_frames, n = motion.n_frames, motion.n_points
    voltage = (
        np.asarray(motion.voltage, dtype=np.float32)
        if motion.voltage is not None
        else np.full((n_frames, n), np.nan, dtype=np.float32)
    )
    # a store's voltage is ground truth unless it holds none (e.g. a prediction of foreign motion)
    ground_truth = motion.voltage is not None and bool(np.isfinite(voltage).all())
    mae = (
        float(np.mean(np.abs(voltage_pred[window - 1 :] - voltage[window - 1 :])))
        if ground_truth
        else None
    )
    times = motion.time if motion.time is not None else np.arange(n_frames, dtype=np.float32)
    attrs: dict[str, Any] = {
        "schema": SCHEMA_VERSION,
        "kind": "prediction",
        "model": str(model_path),
        "model_config": model.config.model_dump(mode="json"),
        "model_epoch": payload.get("epoch"),
        "input": motion.source,
        "version": __version__,
        "ground_truth": ground_truth,
        "time_is_frame_index": motion.time is None
        or bool((motion.attrs or {}).get("time_is_frame_index", False)),
        "particles": n,
        "alignment": pose.as_attrs(mode),
    }
    if motion.attrs is not None:  # what the input simulated, for the readers of this store
        for key in DESCRIBING:
            if key in motion.attrs:
                attrs[key] = motion.attrs[key]
        attrs["input_attrs"] = {k: v for k, v in motion.attrs.items() if k not in DESCRIBING}
    if mae is not None:
        attrs["mae"] = mae
    if voltage_std is not None:
        attrs["uncertainty"] = {"std_scale": model.config.std_scale}
    if query is not None:
        attrs["query"] = {"points": str(points), "tracked_points": query.tracked}

    reference = motion.reference if motion.reference is not None else _foreign_reference(motion)
    with StoreWriter(
        out, reference, n_frames, attrs, with_positions=True, overwrite=overwrite
    ) as writer:
        for k in range(n_frames):
            writer.frame(k, float(times[k]), voltage[k], motion.positions[k])
        writer.extra_frames("voltage_pred", voltage_pred.astype(np.float32))
        if voltage_std is not None:
            writer.extra_frames("voltage_std", voltage_std.astype(np.float32))
        wall = time.perf_counter() - started
        writer.finish(predict_wall_s=round(wall, 3))
    aligned = None if mode == "none" else pose
    return PredictionResult(out, n_frames, n, wall, mae, n_frames - window + 1, aligned)


@dataclass(frozen=True)
class _Query:
    """Motion asked at other points: the observation holding the query points, and how many
    points it tracks (the store's ``query`` attribute)."""

    observation: Observation
    tracked: int


def _at_points(motion: Motion, points: str | Path) -> tuple[Motion, _Query]:
    """The motion of the points at ``points`` (followed from the tracked points), and the
    observation that asks for them; one-line errors for bad points (before any model)."""
    from mech2ep.data.query import QueryMap
    from mech2ep.nn.inputs import read_points

    query = read_points(points)
    seen = motion.observation()
    if seen.mask is not None and seen.mask.ndim == 2:
        raise Mech2epError(
            f"{motion.source}: a mask per frame (T, N); --points needs one mask (N,) for "
            "every frame"
        )
    rest = seen.observed_values(seen.rest)
    try:
        follow = QueryMap.build(query, rest)
    except Mech2epError as exc:
        raise Mech2epError(f"--points {points}: {exc}") from None
    tracked = seen.points[:, seen.observed]
    positions = np.stack([follow.positions(rest, frame) for frame in tracked]).astype(np.float32)
    asked = Observation(seen.points, seen.times, seen.mask, query, seen.rest)
    moved = Motion(
        positions=positions,
        time=motion.time,
        voltage=None,
        reference=None,
        source=f"{motion.source} at the points of {points}",
        attrs=motion.attrs,
    )
    return moved, _Query(asked, int(seen.observed.sum()))


def _foreign_reference(motion: Motion) -> dict[str, NDArray[Any]]:
    """Reference arrays for motion without them: frame 0, unknown directions and regions."""
    n = motion.n_points
    return {
        "positions": motion.positions[0],
        "fiber": np.zeros((n, 3), dtype=np.float32),
        "sheet": np.zeros((n, 3), dtype=np.float32),
        "scar": np.zeros(n, dtype=bool),
        "region": np.full(n, 255, dtype=np.uint8),
    }


def _first_line(exc: BaseException) -> str:
    """An exception's message cut to one line of at most 160 characters (torch's state-dict
    errors list every mismatched tensor on its own line)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    text = " ".join(lines[:2]) if lines else type(exc).__name__
    more = f" (+{len(lines) - 2} lines)" if len(lines) > 2 else ""
    return text[:160] + ("…" if len(text) > 160 else "") + more
