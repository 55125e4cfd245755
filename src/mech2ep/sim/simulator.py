"""SPH electromechanics behind the simulator interface: :class:`SPHSimulator` ("sph").

It maps a :class:`~mech2ep.data.scenario.Scenario` to a
:class:`~mech2ep.sim.config.SimulationConfig` (the scenario's values by their dotted keys,
which are this configuration's own, then the scenario's ``settings``), builds or reads the
heart, and wraps :class:`~mech2ep.sim.coupled.CoupledSimulation` as a
:class:`~mech2ep.data.simulator.SimulationRun`: the scar mask, the heterogeneity's
provenance, the diffusivity as simulated and the backends (CoupledSimulation's accessors)
reach the store through :meth:`SPHRun.provenance`, not through callers reading the solvers.
Before a dataset build, :meth:`SPHSimulator.check` reads every heart file once and refuses a
speed calibration that cannot reach a drawn speed. Units: mm, ms, mm²/ms.
"""

from __future__ import annotations

import math
import os
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from numpy.typing import NDArray

from mech2ep.config import read_yaml, validate, with_overrides
from mech2ep.data.scenario import Scenario
from mech2ep.errors import Mech2epError
from mech2ep.registry import default_duration
from mech2ep.sim.config import SimulationConfig

if TYPE_CHECKING:
    from mech2ep.data.simulator import FrameRecorder
    from mech2ep.geometry.heart import Heart
    from mech2ep.sim.coupled import CoupledSimulation

__all__ = ["SPHRun", "SPHSimulator"]


class SPHSimulator:
    """Total-Lagrangian SPH electromechanics on lattice particles (:mod:`mech2ep.sim`)."""

    name = "sph"

    def configure(self, scenario: Scenario, *, device: str | None = None) -> SimulationConfig:
        """The configuration of a scenario: its values by dotted key, then its ``settings``
        (a spec's fixed keys); ``device`` (None: the settings' or ``auto``). An error is one
        line naming the dotted key."""
        values = scenario.dotted_with_settings()
        if device is not None:
            values["device"] = device
        return SimulationConfig.from_sources(None, values)

    def from_sources(
        self,
        path: Path | None,
        overrides: Mapping[str, Any],
        flags: Mapping[str, str] | None = None,
    ) -> SimulationConfig:
        """One run's configuration from a YAML file and dotted-key overrides (``simulate``).

        With a heart file (``geometry.heart``), ``geometry.dp`` is the heart's own spacing, so
        every default that depends on it (the speed calibration) follows the heart; a
        different ``dp`` given with it is refused. A device this machine lacks is refused.
        """
        data = {} if path is None else read_yaml(path)
        merged = with_overrides(data, overrides)
        _heart_spacing_into(merged, flags or {})
        config = validate(SimulationConfig, merged, None if path is None else str(path), flags)
        if config.device not in ("numpy", "auto"):
            self.check_device(config.device)
        return config

    def load(self, data: Mapping[str, Any]) -> SimulationConfig:
        """A configuration from its JSON (a worker's task, a store's ``config``)."""
        return SimulationConfig.model_validate(dict(data))

    def dump(self, config: SimulationConfig) -> dict[str, Any]:
        """The configuration as JSON (``geometry.shape`` only where a shape is set, so the
        configurations of hearts read as they did before shapes existed)."""
        data = config.model_dump(mode="json")
        if data["geometry"].get("shape") is None:
            del data["geometry"]["shape"]
        return data

    def describe(self, config: SimulationConfig) -> Scenario:
        """The scenario a configuration runs: its Table 3 values, the defaults resolved."""
        g, ep, m = config.geometry, config.electrophysiology, config.mechanics
        return Scenario(
            seed=config.seed,
            duration=config.duration or default_duration(ep.protocol),
            dt_save=config.dt_save,
            template=g.template,
            heart=None if g.heart is None else str(g.heart),
            shape=g.shape,
            dp=g.dp,
            n_deform=g.n_deform,
            sigma_deform=g.sigma_deform,
            theta_epi=g.theta_epi,
            theta_endo=g.theta_endo,
            model=ep.model,
            protocol=ep.protocol,
            d_iso=ep.d_iso,
            d_ratio=ep.d_ratio,
            xi_h=ep.xi_h,
            p_scar=ep.p_scar,
            calibrate_cv=bool(ep.calibrate_cv),  # resolved by SimulationConfig
            cv_fraction=1.0 if ep.cv_fraction is None else ep.cv_fraction,
            s2_radius=ep.s2_radius,
            mechanics=m.enabled,
            material=m.material,
            k_a=m.k_a,
            k_t=m.k_t,
            young=m.young,
        )

    def check_device(self, device: str) -> None:
        """Refuse a device this machine cannot run (``numpy`` and ``auto`` always run)."""
        if device not in ("numpy", "auto"):
            from mech2ep.sim._warp import resolve_device

            resolve_device(device)

    def check(self, configs: Mapping[int, Mapping[str, Any]], fixed: Collection[str] = ()) -> None:
        """Before a build (``configs`` as JSON by index): every heart file readable, every
        calibrated speed reachable at its spacing (docs/decisions.md, issue 30)."""
        spacings = _check_heart_files(configs)
        _check_calibration(configs, spacings, fixed)

    def body(self, config: SimulationConfig) -> Heart:
        """The configuration's heart: read from ``geometry.heart`` or generated from the
        seed."""
        from mech2ep.geometry import Heart, load_heart, make_heart

        g = config.geometry
        if g.heart is not None:
            return load_heart(g.heart)
        if g.shape is not None:
            return Heart.from_shape(
                g.shape, g.dp, config.seed, theta_epi=g.theta_epi, theta_endo=g.theta_endo
            )
        return make_heart(
            g.template,
            config.seed,
            g.dp,
            n_deform=g.n_deform,
            sigma_deform=g.sigma_deform,
            theta_epi=g.theta_epi,
            theta_endo=g.theta_endo,
        )

    def prepare(self, body: Heart, config: SimulationConfig) -> SPHRun:
        """The coupled simulation of the heart, built (solvers, scar, protocol), not run."""
        return SPHRun(body, config)


class SPHRun:
    """One coupled SPH simulation, set up to run: a
    :class:`~mech2ep.data.simulator.SimulationRun` on CoupledSimulation's public accessors."""

    def __init__(self, heart: Heart, config: SimulationConfig) -> None:
        from mech2ep.sim.coupled import CoupledSimulation

        self.heart, self.config = heart, config
        self.simulation: CoupledSimulation = CoupledSimulation(heart, config)
        self.with_positions = self.simulation.solid is not None
        self.n_frames = self.simulation.n_frames
        self.duration = float(self.simulation.duration)

    @property
    def reference(self) -> dict[str, NDArray[Any]]:
        """The heart's reference arrays and the drawn scar."""
        h = self.heart
        return {
            "positions": h.positions,
            "fiber": h.fiber,
            "sheet": h.sheet,
            "scar": self.simulation.scar,
            "region": h.region,
        }

    def provenance(self) -> dict[str, Any]:
        """The heart's provenance and size, the heterogeneity, the EP step (ms), the
        diffusivity as simulated (the configuration's, or calibrated) and the backends."""
        sim, electro = self.simulation, self.config.electrophysiology
        return {
            "heart": self.heart.info,
            "particles": self.heart.n_particles,
            "dp_mm": self.heart.dp,
            "heterogeneity": sim.heterogeneity_provenance(),
            "dt_ms": sim.dt,
            "diffusivity": {
                "d_iso": sim.diffusivity.d_iso,
                "d_ratio": sim.diffusivity.d_ratio,
                "calibrated": electro.calibrate_cv,
                "cv_fraction": electro.cv_fraction,
            },
            "backend": {
                "ep": sim.ep_backend,
                "mechanics": sim.mechanics_backend if self.with_positions else None,
            },
        }

    def run(self, record: FrameRecorder) -> dict[str, Any]:
        """The coupled run, each frame to ``record``; restarts, steps, stimuli and the
        mechanics summary (time step, bulk modulus, sub-steps, wall time)."""
        from mech2ep.sim.coupled import Frame

        def recorder(frame: Frame) -> None:
            record(frame.index, frame.time, frame.voltage, frame.positions)

        result = self.simulation.run([recorder])
        return {
            "restarts": result.restarts,
            "steps": result.steps,
            "stimuli": result.protocol,
            **(result.mechanics or {}),
        }


def _heart_spacing_into(merged: dict[str, Any], flags: Mapping[str, str]) -> None:
    """With a heart file in ``merged`` (``geometry.heart``): set ``geometry.dp`` to its
    spacing, refusing a different one given with it (named by its flag where typed)."""
    geometry = merged.get("geometry")
    if not isinstance(geometry, dict) or not isinstance(geometry.get("heart"), str | Path):
        return
    from mech2ep.geometry import load_heart

    path = geometry["heart"]
    dp = load_heart(path).dp  # a heart file that does not read: one line, before any work
    given = geometry.get("dp")
    if given is not None and not (isinstance(given, int | float) and math.isclose(given, dp)):
        name = flags.get("geometry.dp", "geometry.dp")
        raise Mech2epError(
            f"{name} {given}: the heart file {path} has its own spacing, {dp:g} mm; "
            f"leave {name} out with a heart file"
        )
    merged["geometry"] = {**geometry, "dp": dp}


def _first_line(exc: BaseException) -> str:
    """An exception as one line: its message (a Mech2epError) or ``Type: message``."""
    text = str(exc).strip().splitlines()
    message = text[0] if text else ""
    if isinstance(exc, Mech2epError):
        return message or type(exc).__name__
    return f"{type(exc).__name__}: {message}" if message else type(exc).__name__


def _check_heart_files(configs: Mapping[int, Mapping[str, Any]]) -> dict[str, float]:
    """The spacing (mm) of each heart file the configurations name (a spec's
    ``fixed.geometry.heart``), each read once, so an unreadable one fails in one line
    before any simulation runs."""
    from mech2ep.geometry import load_heart

    paths = {c["geometry"]["heart"] for c in configs.values() if c["geometry"]["heart"]}
    spacings = {}
    for path in sorted(paths):
        where = f"dataset spec fixed.geometry.heart {path}"
        if not Path(path).is_file():
            raise Mech2epError(f"{where}: no such file")
        if not os.access(path, os.R_OK):
            raise Mech2epError(f"{where}: cannot be read (permission denied)")
        try:
            spacings[path] = load_heart(path).dp  # VTK's own output silenced there
        except Exception as exc:  # pyvista and VTK raise what they like
            reason = _first_line(exc).removeprefix(f"{path}: ")
            raise Mech2epError(f"{where}: not a readable heart ({reason})") from None
    return spacings


def _check_calibration(
    configs: Mapping[int, Mapping[str, Any]], spacings: dict[str, float], fixed: Collection[str]
) -> None:
    """Refuse, before any work, a calibrated model whose slowest drawn wave the speed
    calibration cannot reach at the build's spacing (docs/decisions.md, issue 30).

    At a coarse spacing the discrete wave blocks below some diffusivity and runs faster than
    the continuum above it, so the smallest calibrated diffusivity of each (model, dp) is the
    one that fails; it is looked up in the shipped table or searched (and cached) here.
    """
    from mech2ep.sim.calibration import speed_factor

    slowest: dict[tuple[str, float], tuple[float, set[str]]] = {}
    for config in configs.values():
        ep = config["electrophysiology"]
        if not ep["calibrate_cv"]:
            continue
        heart = config["geometry"]["heart"]
        dp = spacings[heart] if heart else float(config["geometry"]["dp"])
        d = ep["cv_fraction"] ** 2 * ep["d_iso"] * min(1.0, ep["d_ratio"])
        least, protocols = slowest.get((ep["model"], dp), (math.inf, set()))
        slowest[(ep["model"], dp)] = (min(least, d), protocols | {ep["protocol"]})
    failures = []
    for (model, dp), (d, protocols) in sorted(slowest.items()):
        try:
            speed_factor(model, dp, d)
        except Mech2epError:
            failures.append((model, dp, d, protocols))
    if failures:
        raise Mech2epError(_unserved(failures, "electrophysiology.calibrate_cv" in fixed))


def _unserved(failures: list[tuple[str, float, float, set[str]]], fixed: bool) -> str:
    """The one-line refusal of calibrated (model, dp, D, protocols) that no factor serves."""
    from mech2ep.sim.calibration import FACTOR_RANGE, table_spacings

    waves = " or ".join(f"{m} at dp {dp:g} mm, D {d:g} mm²/ms" for m, dp, d, _ in failures)
    protocols = "/".join(sorted(set().union(*(f[3] for f in failures))))
    key = "fixed.electrophysiology.calibrate_cv" if fixed else "electrophysiology.calibrate_cv"
    models = sorted({f[0] for f in failures})
    served = "; ".join(
        f"{m} at dp {', '.join(f'{x:g}' for x in table_spacings(m)) or 'none'} mm" for m in models
    )
    return (
        f"speed calibration: no factor in {FACTOR_RANGE} reaches the continuum speed of {waves}, "
        f"which {key} ({protocols}) asks for; build at a spacing the calibration serves "
        f"(its table: {served}) or leave {', '.join(models)} out of {key}"
    )
