"""FEM electromechanics behind the simulator interface: :class:`FEMSimulator` ("fem").

It maps a :class:`~mech2ep.data.scenario.Scenario` to a :class:`~mech2ep.fem.config.FEMConfig`
(what the FEM cannot run, e.g. another ionic model or a scar, is a one-line error naming the
dotted key), builds or reads the mesh and its fibres (:class:`FEMBody`), and wraps the
monodomain and the quasi-static solid as a :class:`~mech2ep.data.simulator.SimulationRun`,
so ``mech2ep simulate --simulator fem``, ``mech2ep fem simulate`` and a dataset build write
the same store as the SPH simulator: the mesh nodes are its points. Units: mm, ms, mm²/ms.
"""

from __future__ import annotations

import os
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mech2ep.config import read_yaml, validate, with_overrides
from mech2ep.data.scenario import DOTTED, Scenario
from mech2ep.errors import Mech2epError
from mech2ep.fem.config import FEMConfig

if TYPE_CHECKING:
    from mech2ep.data.simulator import FrameRecorder
    from mech2ep.fem.fibres import Fibres
    from mech2ep.fem.mesh import TetMesh

__all__ = ["SURFACE_SUFFIXES", "FEMBody", "FEMRun", "FEMSimulator"]

#: A scenario's ``heart`` file with one of these suffixes is a surface to mesh, else a mesh.
SURFACE_SUFFIXES = (".stl", ".vtp", ".ply", ".obj", ".off")
#: Scenario fields the FEM has no counterpart for: the value it runs (a scenario must hold
#: it), and why.
_FIXED: dict[str, tuple[Any, str]] = {
    "xi_h": (0.0, "no heterogeneity is modelled (0 only)"),
    "p_scar": (0.0, "no scar is modelled (0 only)"),
    "calibrate_cv": (False, "the diffusivities are used as given (no speed calibration)"),
    "shape": (None, "meshes hearts only (give a shape's surface as a heart file)"),
}


@dataclass(frozen=True)
class FEMBody:
    """What a run happens on: the tetrahedral mesh, its fibres and its nodes' regions."""

    mesh: TetMesh
    fibres: Fibres
    region: NDArray[np.uint8]

    @property
    def spacing(self) -> float:
        """Mean edge length of the mesh, mm (the store's ``dp_mm``)."""
        return mean_edge(self.mesh.nodes, self.mesh.tets)


def mean_edge(nodes: NDArray[np.float64], tets: NDArray[np.int64]) -> float:
    """Mean length of the tetrahedra's edges, mm (each edge once)."""
    pairs = np.concatenate([tets[:, [i, j]] for i in range(4) for j in range(i + 1, 4)])
    pairs = np.unique(np.sort(pairs, axis=1), axis=0)
    return float(np.linalg.norm(nodes[pairs[:, 0]] - nodes[pairs[:, 1]], axis=1).mean())


class FEMSimulator:
    """Finite-element electromechanics on P1 tetrahedra (:mod:`mech2ep.fem`)."""

    name = "fem"

    def configure(self, scenario: Scenario, *, device: str | None = None) -> FEMConfig:
        """The configuration of a scenario: its shared values, then its ``settings`` (the
        FEM's own dotted keys, e.g. ``electrophysiology.site``)."""
        if device is not None:
            self.check_device(device)
        if scenario.model != "AP" or scenario.protocol != "S1":
            key = "model" if scenario.model != "AP" else "protocol"
            raise Mech2epError(
                f"{_dotted(key)} {getattr(scenario, key)}: the FEM simulator runs AP focal "
                "(S1) waves only"
            )
        for name, (value, why) in _FIXED.items():
            if getattr(scenario, name) != value:
                raise Mech2epError(
                    f"{_dotted(name)} {getattr(scenario, name)}: the FEM simulator: {why}"
                )
        values: dict[str, Any] = {
            "seed": scenario.seed,
            "duration": scenario.duration,
            "dt_save": scenario.dt_save,
            "geometry.resolution": scenario.dp,
            "electrophysiology.d_iso": scenario.d_iso,
            "electrophysiology.d_ratio": scenario.d_ratio,
            "mechanics.enabled": scenario.mechanics,
            "mechanics.material": scenario.material,
            "mechanics.k_a": scenario.k_a,
            "mechanics.k_t": scenario.k_t,
            "mechanics.young": scenario.young,
        }
        if scenario.theta_endo is not None:
            values["geometry.alpha_endo"] = scenario.theta_endo
        if scenario.theta_epi is not None:
            values["geometry.alpha_epi"] = scenario.theta_epi
        if scenario.heart is not None:
            kind = "surface" if Path(scenario.heart).suffix.lower() in SURFACE_SUFFIXES else "mesh"
            values[f"geometry.{kind}"] = scenario.heart
        return self.from_sources(None, {**values, **scenario.settings})

    def from_sources(
        self,
        path: Path | None,
        overrides: Mapping[str, Any],
        flags: Mapping[str, str] | None = None,
    ) -> FEMConfig:
        """One run's configuration from a YAML file of FEM keys (optional) and dotted-key
        overrides; an error names the flag where one was typed, else the key."""
        data = {} if path is None else read_yaml(path)
        merged = with_overrides(data, overrides)
        return validate(FEMConfig, merged, None if path is None else str(path), flags)

    def load(self, data: Mapping[str, Any]) -> FEMConfig:
        """A configuration from its JSON (a worker's task, a store's ``config``)."""
        return FEMConfig.model_validate(dict(data))

    def dump(self, config: FEMConfig) -> dict[str, Any]:
        """The configuration as JSON."""
        return config.model_dump(mode="json")

    def describe(self, config: FEMConfig) -> Scenario:
        """The scenario a configuration runs, in the simulator-neutral terms readers use: the
        mesh file (or ``fem:generated``) as ``heart``, the element size as ``dp``."""
        g, ep, m = config.geometry, config.electrophysiology, config.mechanics
        source = g.mesh or g.surface
        return Scenario(
            seed=config.seed,
            duration=config.duration,
            dt_save=config.dt_save,
            heart=str(source) if source is not None else "fem:generated",
            dp=g.element_size,
            theta_endo=g.alpha_endo,
            theta_epi=g.alpha_epi,
            model=ep.model,
            protocol=ep.protocol,
            d_iso=ep.d_iso,
            d_ratio=ep.d_ratio,
            calibrate_cv=False,
            cv_fraction=1.0,
            mechanics=m.enabled,
            material=m.material,
            k_a=m.k_a,
            k_t=m.k_t,
            young=m.young,
        )

    def check_device(self, device: str) -> None:
        """The FEM runs on the CPU (SciPy): ``auto``, ``cpu`` and ``numpy`` are accepted."""
        if device not in ("auto", "cpu", "numpy"):
            raise Mech2epError(f"--device {device}: the FEM simulator runs on the CPU only")

    def check(self, configs: Mapping[int, Mapping[str, Any]], fixed: Collection[str] = ()) -> None:
        """Before a build: every mesh or surface file the configurations name exists and
        can be read."""
        for config in configs.values():
            geometry = config["geometry"]
            for key in ("mesh", "surface"):
                path = geometry.get(key)
                if path is None:
                    continue
                where = f"geometry.{key} {path}"
                if not Path(path).is_file():
                    raise Mech2epError(f"{where}: no such file")
                if not os.access(path, os.R_OK):
                    raise Mech2epError(f"{where}: cannot be read (permission denied)")

    def body(self, config: FEMConfig) -> FEMBody:
        """The mesh (generated from the seed, or the configuration's file), its fibres and
        regions."""
        from mech2ep.fem.fibres import ldrb_fibres
        from mech2ep.fem.mesh import biventricular_mesh, mesh_surface, read_mesh, regions

        g = config.geometry
        if g.mesh is not None:
            mesh = read_mesh(g.mesh)
        elif g.surface is not None:
            mesh = mesh_surface(g.surface, g.element_size)
        else:
            mesh = biventricular_mesh(g.element_size, config.seed)
        fibres = ldrb_fibres(mesh, alpha_endo=g.alpha_endo, alpha_epi=g.alpha_epi)
        return FEMBody(mesh, fibres, regions(mesh))

    def prepare(self, body: FEMBody, config: FEMConfig) -> FEMRun:
        """The monodomain and, with mechanics, the solid, built; nothing run yet."""
        return FEMRun(body, config)


class FEMRun:
    """One FEM simulation set up to run (a :class:`~mech2ep.data.simulator.SimulationRun`)."""

    def __init__(self, body: FEMBody, config: FEMConfig) -> None:
        from mech2ep.fem.ep import Monodomain, Stimulus
        from mech2ep.fem.mechanics import MechanicsOptions, QuasiStaticSolid
        from mech2ep.fem.mesh import stimulus_site

        self.body, self.config = body, config
        mesh, ep = body.mesh, config.electrophysiology
        self.site = np.asarray(stimulus_site(mesh, ep.site), float)
        centre = (float(self.site[0]), float(self.site[1]), float(self.site[2]))
        stimulus = Stimulus(centre=centre, radius_mm=ep.stimulus_radius, period_ms=ep.period)
        self.ep = Monodomain(
            mesh.nodes, mesh.tets, body.fibres.fiber, ep.d_iso, ep.d_ratio, ep.dt, stimulus
        )
        self.solid: QuasiStaticSolid | None = None
        m = config.mechanics
        if m.enabled:
            options = MechanicsOptions(
                material=m.material,
                k_a=m.k_a,
                young=m.young,
                poisson=m.poisson,
                boundary=m.boundary,
                base_stiffness=m.base_stiffness,
                linear_solver=m.linear_solver,
                drag=m.drag,
                viscosity=m.viscosity,
            )
            self.solid = QuasiStaticSolid(
                mesh.nodes,
                mesh.tets,
                body.fibres.fiber,
                body.fibres.sheet,
                mesh.base_nodes(),
                options,
            )
        self.with_positions = self.solid is not None
        self.n_frames = config.n_frames
        self.duration = (self.n_frames - 1) * config.dt_save

    @property
    def reference(self) -> dict[str, NDArray[Any]]:
        """The mesh nodes as the store's points, their fibres, no scar, their regions."""
        mesh, fibres = self.body.mesh, self.body.fibres
        return {
            "positions": mesh.nodes.astype(np.float32),
            "fiber": fibres.fiber.astype(np.float32),
            "sheet": fibres.sheet.astype(np.float32),
            "scar": np.zeros(mesh.n_nodes, bool),
            "region": self.body.region.astype(np.uint8),
        }

    def provenance(self) -> dict[str, Any]:
        """The mesh's provenance and size, the EP step, the stimulus and the formulation."""
        mesh, config = self.body.mesh, self.config
        return {
            "heart": dict(mesh.source),
            "particles": int(mesh.n_nodes),
            "dp_mm": round(self.body.spacing, 4),
            "dt_ms": config.electrophysiology.dt,
            "fem": {
                "nodes": int(mesh.n_nodes),
                "tetrahedra": int(mesh.n_tets),
                "element_size_mm": config.geometry.element_size,
                "mean_edge_mm": round(self.body.spacing, 4),
                "stimulus_site_mm": [round(float(x), 3) for x in self.site],
                "elements": "P1 tetrahedra",
                "electrophysiology": "Aliev-Panfilov monodomain (docs/fem.md)",
                "mechanics": (
                    f"quasi-static Holzapfel-Ogden, {config.mechanics.boundary} base"
                    + (
                        f", damped (drag {config.mechanics.drag:g} kPa·ms/mm², viscosity "
                        f"{config.mechanics.viscosity:g} kPa·ms, backward Euler per frame)"
                        if config.mechanics.drag > 0 or config.mechanics.viscosity > 0
                        else ""
                    )
                    if self.with_positions
                    else None
                ),
                "linear_solver": (self.solid.linear_solver if self.solid is not None else None),
            },
        }

    def run(self, record: FrameRecorder) -> dict[str, Any]:
        """Every saved frame to ``record``; the split of the wall time and the solvers'
        statistics."""
        from mech2ep.fem.coupled import run_loop

        config = self.config
        timings = run_loop(
            self.ep,
            self.solid,
            n_frames=self.n_frames,
            steps_per_frame=config.steps_per_frame,
            dt=config.electrophysiology.dt,
            dt_save=config.dt_save,
            k_t=config.mechanics.k_t * config.mechanics.tension_scale,
            record=record,
            max_wall=config.max_wall,
        )
        summary: dict[str, Any] = {"restarts": 0, "steps": self.n_frames * config.steps_per_frame}
        summary["fem_timings"] = timings.as_dict()
        if self.solid is not None:
            summary["fem_mechanics"] = _json_ready(self.solid.stats)
        return summary


def _dotted(name: str) -> str:
    return DOTTED.get(name, name)


def _json_ready(stats: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in stats.items():
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, float):
            value = round(value, 6)
        if isinstance(value, int | float | str | bool) or value is None:
            out[key] = value
    return out
