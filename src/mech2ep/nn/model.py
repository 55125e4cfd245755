"""The trained model as users hold it: network + voxelisation + input convention, and prediction.

``Mech2epModel`` maps a batch of point clouds with 5 displacement fields per point to the
normalised voltage per point. Its ``ModelConfig`` fixes everything prediction must repeat from
training: the voxel size, the window length, how displacements are formed (frame-to-frame or
relative to the window's first frame) and the scale dividing them.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import torch
from numpy.typing import NDArray
from pydantic import Field

from mech2ep.config import Strict
from mech2ep.data.features import observation_inputs, window_displacements
from mech2ep.data.observation import Observation
from mech2ep.data.query import QueryMap, masked_inputs
from mech2ep.errors import Mech2epError
from mech2ep.nn.dense import dense_forward
from mech2ep.nn.network import NetworkConfig, ResUNet
from mech2ep.nn.voxel import voxelise
from mech2ep.progress import Progress
from mech2ep.registry import WINDOW

__all__ = [
    "BACKENDS",
    "Mech2epModel",
    "ModelConfig",
    "check_backend",
    "resolve_backend",
    "window_features",
]

#: How the network's convolutions run: ocnn's octree, or dense grids (mech2ep.nn.dense) —
#: the same function and parameters, so any checkpoint runs on either.
BACKENDS = ("sparse", "dense")


def check_backend(name: str, what: str = "backend") -> str:
    """``name`` if it is one of :data:`BACKENDS`, else a one-line :class:`Mech2epError` naming
    ``what`` (the parameter or option)."""
    if name not in BACKENDS:
        raise Mech2epError(f"{what} {name}: choose {' or '.join(BACKENDS)}")
    return name


def resolve_backend(name: str, device: torch.device, what: str = "backend") -> str:
    """``name`` checked (:func:`check_backend`, naming ``what``), with ``auto`` resolved for
    prediction on ``device``: dense on the CPU (the same prediction, 0.29-0.36x the sparse
    time at 80,000 points, docs/benchmarks.md "Training speed"), sparse on CUDA (where ocnn's
    kernels are the measured path)."""
    if name == "auto":
        return "dense" if device.type == "cpu" else "sparse"
    return check_backend(name, what)


class ModelConfig(Strict):
    """What a model needs besides its weights (saved in every checkpoint)."""

    network: NetworkConfig = Field(default_factory=NetworkConfig)
    voxel_size: float = Field(
        default=1.0, gt=0, description="voxel edge, mm (the particle spacing)"
    )
    window: int = Field(
        default=WINDOW, ge=2, description="frames per window (window − 1 displacement fields)"
    )
    displacement: Literal["frame", "first"] = "frame"
    rate: bool = Field(
        default=False,
        description="displacements divided by the frame interval, × 20 ms (needs frame times)",
    )
    feature_scale: float = Field(
        default=1.0,
        gt=0,
        description="mm; displacements are divided by it (RMS of the training data)",
    )
    std_scale: float = Field(
        default=1.0,
        gt=0,
        description="a gaussian head's standard deviation is multiplied by it (calibration, "
        "mech2ep.analysis.calibration.std_scale, fitted on validation data)",
    )
    mask_channel: bool = Field(
        default=False,
        description="one more input channel: 1 at observed points, 0 at query points "
        "(mech2ep.data.query); such a model predicts at points other than the observed",
    )

    @property
    def displacement_channels(self) -> int:
        """3 · (window − 1): the displacement features per point."""
        return 3 * (self.window - 1)


def window_features(
    positions: NDArray[np.floating],
    displacement: Literal["frame", "first"],
    times: NDArray[np.floating] | None = None,
) -> NDArray[np.float32]:
    """Positions of one window (W, N, 3), mm → displacement features (N, 3·(W−1)), mm, ordered
    [d₁x, d₁y, d₁z, d₂x, …]: ``SampleDataset``'s samples (``window_displacements``); rates
    (mm per 20 ms) when the window's frame ``times`` (W,), ms, are given."""
    d = window_displacements(positions, displacement, times)
    return np.ascontiguousarray(d.reshape(len(d), -1), dtype=np.float32)


class Mech2epModel(torch.nn.Module):
    """Point clouds with displacement features → normalised voltage per point."""

    def __init__(self, config: ModelConfig, backend: str = "sparse") -> None:
        super().__init__()
        expected = config.displacement_channels + int(config.mask_channel)
        if config.network.in_channels != expected:
            raise ValueError(
                f"network in_channels {config.network.in_channels} != 3 × (window − 1)"
                f"{' + 1 (mask)' if config.mask_channel else ''} = {expected}"
            )
        self.config = config
        self.network = ResUNet(config.network)
        self.backend = backend

    @property
    def has_uncertainty(self) -> bool:
        """Whether the network predicts a standard deviation beside the voltage (the
        ``gaussian`` head, trained with the gaussian_nll loss)."""
        return self.network.head_kind.name == "gaussian"

    @property
    def backend(self) -> str:
        """``"sparse"`` (ocnn) or ``"dense"`` (conv3d grids; 2.8× faster for ``tiny`` on two CPU
        cores, docs/benchmarks.md): how :meth:`forward` runs; not part of the checkpoint."""
        return self._backend

    @backend.setter
    def backend(self, name: str) -> None:
        self._backend = check_backend(name)

    def forward(
        self,
        points: torch.Tensor,
        features: torch.Tensor,
        batch: torch.Tensor,
        batch_size: int,
    ) -> torch.Tensor:
        """(ΣN, 3) mm, (ΣN, F) mm (and the mask column last, for a model with a mask
        channel), (ΣN,) sample index → the head's prediction per point: (ΣN,) voltage in
        (0, 1) for the ``sigmoid`` head (:mod:`mech2ep.nn.heads`)."""
        scaled = features / self.config.feature_scale
        if self.config.mask_channel:  # the mask is not a displacement
            scaled = torch.cat([scaled[:, :-1], features[:, -1:]], dim=1)
        voxels = voxelise(points, scaled, batch, batch_size, self.config.voxel_size)
        if self.backend == "dense":
            out = dense_forward(self.network, voxels)
        else:
            out = self.network(voxels.features, voxels.octree, voxels.depth)
        return voxels.to_points(out)

    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    @torch.no_grad()
    def predict(
        self,
        positions: NDArray[np.floating],
        *,
        time: NDArray[np.floating] | None = None,
        batch_size: int = 4,
        progress: Progress | None = None,
    ) -> NDArray[np.float32]:
        """Voltage at every frame of a motion sequence.

        Parameters
        ----------
        positions : (T, N, 3) positions of the same N points in T frames, mm
        time : (T,) frame times, ms; needed by a model trained on displacement rates
        batch_size : windows per network call
        progress : ``progress(done, total)``: ``done`` of the ``total`` frames to predict
            (T − window + 1) are predicted; called with 0 before the first network call and
            after each one. None: quiet

        Returns
        -------
        (T, N) float32 normalised voltage; frame t ≥ window − 1 is predicted from frames
        t − window + 1 … t, earlier frames are NaN.
        """
        x = np.asarray(positions)
        if x.ndim != 3 or x.shape[2] != 3:
            raise ValueError(f"positions of shape {x.shape}: need (T, N, 3)")
        times = None
        if self.config.rate:
            if time is None:
                raise ValueError("this model takes displacement rates: give the frame times")
            times = np.asarray(time, dtype=np.float64)
            if times.shape != (x.shape[0],):
                raise ValueError(f"time of shape {times.shape} for {x.shape[0]} frames")
        seen = Observation(points=x, times=times)
        return self.predict_observation(seen, batch_size=batch_size, progress=progress)

    @torch.no_grad()
    def predict_observation(
        self,
        observation: Observation,
        *,
        batch_size: int = 4,
        progress: Progress | None = None,
    ) -> NDArray[np.float32]:
        """Voltage at every frame of an :class:`~mech2ep.data.observation.Observation`.

        As :meth:`predict`: (T, N) float32, NaN before frame window − 1, and NaN at the
        points a window does not observe (its mask). With ``query`` points (a model with a
        mask channel only, ``ModelConfig.mask_channel``): (T, M) at the query points, which
        follow the observed motion (:mod:`mech2ep.data.query`).
        """
        return self._predict_frames(observation, batch_size, progress, with_std=False)[0]

    @torch.no_grad()
    def predict_uncertainty(
        self,
        observation: Observation,
        *,
        batch_size: int = 4,
        progress: Progress | None = None,
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """The voltage (as :meth:`predict_observation`) and its standard deviation (the same
        shape, normalised voltage; the gaussian head's, × ``config.std_scale``). A model
        without the gaussian head has no uncertainty: a ValueError."""
        if not self.has_uncertainty:
            raise ValueError(
                "this model predicts no uncertainty (its head is "
                f"{self.network.head_kind.name}); train with loss gaussian_nll"
            )
        voltage, std = self._predict_frames(observation, batch_size, progress, with_std=True)
        assert std is not None
        return voltage, std

    def _predict_frames(
        self,
        observation: Observation,
        batch_size: int,
        progress: Progress | None,
        *,
        with_std: bool,
    ) -> tuple[NDArray[np.float32], NDArray[np.float32] | None]:
        query = None
        if observation.query is not None:
            if not self.config.mask_channel:
                raise ValueError(
                    "this model predicts at the observed points only (it was trained without "
                    "a mask channel); predict without query points or use a model trained "
                    "with imaging augmentation"
                )
            if observation.mask is not None and observation.mask.ndim == 2:
                raise ValueError("query points need one mask for every frame, (N,)")
            rest = observation.observed_values(observation.rest)
            query = QueryMap.build(observation.query, rest)
        if self.config.rate and observation.times is None:
            raise ValueError("this model takes displacement rates: give the frame times")
        w = self.config.window
        frames = observation.n_frames
        n = observation.n_points if query is None else len(query.rest)
        out = np.full((frames, n), np.nan, dtype=np.float32)
        std = np.full((frames, n), np.nan, dtype=np.float32) if with_std else None
        targets = list(range(w - 1, frames))
        was_training = self.training
        self.eval()
        try:
            chunks = [targets[i : i + batch_size] for i in range(0, len(targets), batch_size)]
            done = 0
            if progress:
                progress(done, len(targets))
            for chunk in chunks:
                windows = [observation.window(t - w + 1, w) for t in chunk]
                outputs = self._predict_windows(windows, query, with_std=with_std)
                for t, seen, (voltage, sigma) in zip(chunk, windows, outputs, strict=True):
                    where = seen.observed if query is None else slice(None)
                    out[t, where] = voltage
                    if std is not None:
                        std[t, where] = sigma
                done += len(chunk)
                if progress:
                    progress(done, len(targets))
        finally:
            self.train(was_training)
        return out, std

    def _predict_windows(
        self, windows: list[Observation], query: QueryMap | None = None, *, with_std: bool = False
    ) -> list[tuple[NDArray[np.float32], NDArray[np.float32] | None]]:
        """One network call on windows of ``config.window`` frames: the voltage at each
        window's observed points (or at the ``query`` points) in its last frame
        (:func:`~mech2ep.data.features.observation_inputs`, and for a model with a mask
        channel :func:`~mech2ep.data.query.masked_inputs`)."""
        config = self.config
        inputs: list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]] = []
        for seen in windows:
            if config.mask_channel:
                inputs.append(
                    masked_inputs(seen, config.displacement, rate=config.rate, query=query)
                )
            else:
                x, d = observation_inputs(seen, config.displacement, rate=config.rate)
                inputs.append((x, d.reshape(len(d), -1), np.arange(len(x), dtype=np.int64)))
        points = np.concatenate([x for x, _, _ in inputs]).astype(np.float32)
        features = np.concatenate([f for _, f, _ in inputs]).astype(np.float32)
        sizes = [len(x) for x, _, _ in inputs]
        batch = np.repeat(np.arange(len(windows)), sizes)
        device = self.device
        out = self(
            torch.from_numpy(points).to(device),
            torch.from_numpy(features).to(device),
            torch.from_numpy(batch).to(device),
            len(windows),
        )
        voltage = self.network.head_kind.voltage(out).float().cpu().numpy()
        cuts = np.cumsum(sizes)[:-1]
        parts = np.split(voltage, cuts)
        if with_std:  # the gaussian head's log-variance, calibrated
            sigma = (0.5 * out[:, 1].float()).exp().cpu().numpy() * config.std_scale
            spreads: list[NDArray[np.float32] | None] = list(np.split(sigma, cuts))
        else:
            spreads = [None] * len(parts)
        return [
            (part[at], None if spread is None else spread[at])
            for part, spread, (_, _, at) in zip(parts, spreads, inputs, strict=True)
        ]
