"""The figures of docs/fem.md: the SPH and FEM activation maps of one slab, and a FEM heart.

1. ``fem_vs_sph_slab.png``: activation times (ms) of the verify-fem slab (24 × 24 × 2 mm, fibres
   at 30°, a 4 mm stimulus at the centre) in the SPH particle solver and the FEM monodomain at
   the same spacing, and their difference on the FEM nodes.
2. ``fem_heart.png``: a generated FEM heart at the "low" resolution: its tetrahedral surface
   coloured by region, the helix angle of the fibres, and the activation time of a focal LV
   beat (electrophysiology only, so the figure takes seconds).

    python benchmarks/fem_figures.py [--dp 0.5] [--out docs/figures]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def slab_figure(dp: float, out: Path) -> None:
    """SPH | FEM | FEM − SPH activation maps in the slab's mid-plane."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.interpolate import RegularGridInterpolator

    from mech2ep.verify.crosscheck import SLAB_SIZE, compare_slab, fem_slab_times, sph_slab_times

    x, t_sph = sph_slab_times(dp)
    nodes, t_fem = fem_slab_times(dp)
    comparison = compare_slab(dp)
    axes = [np.unique(x[:, k]) for k in range(3)]
    planar = np.nanmean(t_sph.reshape(len(axes[0]), len(axes[1]), len(axes[2])), axis=2)
    bottom = np.isclose(nodes[:, 2], 0.0)
    fem_xy, fem_t = nodes[bottom, :2], t_fem[bottom]
    sph_at_fem = RegularGridInterpolator(axes[:2], planar, bounds_error=False)(fem_xy)
    fig, panels = plt.subplots(1, 3, figsize=(12, 4), constrained_layout=True)
    top = float(np.nanmax(fem_t))
    extent = (0.0, SLAB_SIZE, 0.0, SLAB_SIZE)
    image = panels[0].imshow(planar.T, origin="lower", extent=extent, vmin=0, vmax=top)
    panels[0].set_title(f"SPH, dp {dp:g} mm ({len(x)} particles)")
    panels[1].tricontourf(fem_xy[:, 0], fem_xy[:, 1], fem_t, levels=30, vmin=0, vmax=top)
    panels[1].set_title(f"FEM, h {dp:g} mm ({len(nodes)} nodes)")
    fig.colorbar(image, ax=panels[:2], label="activation time (ms)", shrink=0.85)
    diff = fem_t - sph_at_fem
    ok = np.isfinite(diff)
    bound = float(np.nanmax(np.abs(diff)))
    shown = panels[2].tricontourf(
        fem_xy[ok, 0], fem_xy[ok, 1], diff[ok], levels=30, cmap="RdBu_r", vmin=-bound, vmax=bound
    )
    panels[2].set_title(
        f"FEM − SPH: r {comparison.correlation:.4f},\nmean |Δ| "
        f"{comparison.relative_difference:.1%} of {comparison.total_activation_ms:.0f} ms"
    )
    fig.colorbar(shown, ax=panels[2], label="ms", shrink=0.85)
    for panel in panels:
        panel.set_xlabel("x (mm)")
        panel.set_ylabel("y (mm)")
        panel.set_aspect("equal")
    fig.savefig(out / "fem_vs_sph_slab.png", dpi=110)
    print(f"wrote {out / 'fem_vs_sph_slab.png'}: {comparison}")


def heart_figure(out: Path) -> None:
    """Regions, helix angle and the activation map of a focal LV beat on a FEM heart."""
    from mech2ep.activation import ActivationTimes
    from mech2ep.data.simulator import get_simulator

    fem = get_simulator("fem")
    config = fem.from_sources(None, {"duration": 400.0, "mechanics.enabled": False})
    body = fem.body(config)
    run = fem.prepare(body, config)
    times = ActivationTimes(body.mesh.n_nodes)
    times(0.0, run.ep.u)
    for _ in range(4000):
        run.ep.step()
        times(run.ep.t, run.ep.u)
    import os

    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv

    mesh, fibres = body.mesh, body.fibres
    x = mesh.nodes
    # helix angle: the fibre's elevation out of the circumferential direction about z
    # (sign-invariant: f and −f are the same fibre)
    radial = np.c_[x[:, 0], x[:, 1], np.zeros(len(x))]
    radial /= np.maximum(np.linalg.norm(radial, axis=1), 1e-9)[:, None]
    circumferential = np.cross([0.0, 0.0, 1.0], radial)
    f = fibres.fiber
    along = (f * circumferential).sum(axis=1)
    helix = np.degrees(np.arctan(f[:, 2] / np.where(np.abs(along) < 1e-9, 1e-9, along)))
    cells = np.c_[np.full(mesh.n_tets, 4), mesh.tets].ravel()
    grid = pv.UnstructuredGrid(cells, np.full(mesh.n_tets, pv.CellType.TETRA), x)
    grid["region"] = body.region.astype(float)
    grid["helix angle (deg)"] = helix
    grid["activation (ms)"] = times.times
    cut = grid.clip(normal=(0.0, 1.0, 0.0), origin=(0.0, 0.0, 0.0))  # open it to show the wall
    plotter = pv.Plotter(shape=(1, 3), off_screen=True, window_size=(1500, 520))
    shown = (
        ("region", "tab10", (0, 9)),
        ("helix angle (deg)", "coolwarm", (-70, 70)),
        ("activation (ms)", "viridis", None),
    )
    for k, (name, cmap, limits) in enumerate(shown):
        plotter.subplot(0, k)
        plotter.add_mesh(
            cut, scalars=name, cmap=cmap, clim=limits, nan_color="lightgrey",
            scalar_bar_args={"title": name, "vertical": False},
        )  # fmt: skip
        plotter.camera_position = [(-40, 230, 60), (20, 0, -25), (0, 0, 1)]
    plotter.subplot(0, 0)
    plotter.add_text(
        f"FEM heart, low: {mesh.n_nodes} nodes, {mesh.n_tets} tets, mean edge "
        f"{body.spacing:.1f} mm; clipped at y = 0",
        font_size=9,
    )
    plotter.screenshot(out / "fem_heart.png")
    plotter.close()
    print(f"wrote {out / 'fem_heart.png'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dp", type=float, default=0.5)
    parser.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    slab_figure(args.dp, args.out)
    heart_figure(args.out)


if __name__ == "__main__":
    main()
