"""Figure and statistics of the Perlin-noise heterogeneity and scar on a particle heart.

Draws c_i = 1 + ξ_h ξ_i, the gating scale 1 + ξ_h ξ'_i and the scar on a long-axis and a
short-axis slice of ``make_heart(1, seed=0, dp=2)``, saves the PNG, and prints the statistics
table of ``docs/heterogeneity.md`` (noise on a large random cloud; fields over 20 draws on the
heart). Takes about 20 s on one core.

    python benchmarks/heterogeneity_figure.py [--out docs/figures/heterogeneity.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import scipy.sparse as sp
from matplotlib.colors import ListedColormap
from matplotlib.layout_engine import ConstrainedLayoutEngine
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from mech2ep.geometry import Heart, make_heart
from mech2ep.sim.heterogeneity import (
    DEFAULT_BLOCK_SIZE,
    DEFAULT_SCAR_BLOCK_SIZE,
    Heterogeneity,
    make_heterogeneity,
    perlin_noise,
)

XI_H = 0.3  # top of the paper's range, so the pattern is easy to see
P_SCAR = 0.1
SEED = 2024


def slab(heart: Heart, axis: int, value: float) -> NDArray[np.bool_]:
    """Particles in the one-particle-thick slab nearest to ``positions[:, axis] == value``."""
    x = heart.positions[:, axis]
    nearest = x[np.argmin(np.abs(x - value))]
    return np.abs(x - nearest) < 0.25 * heart.dp


def tiles(
    points: NDArray[np.float64], values: NDArray[np.float64], dp: float
) -> tuple[NDArray[np.float64], list[float]]:
    """Lattice particles of a slab as an image (NaN outside the tissue) and its extent, mm."""
    lo = points.min(axis=0)
    ij = np.rint((points - lo) / dp).astype(int)
    image = np.full(ij.max(axis=0)[::-1] + 1, np.nan)
    image[ij[:, 1], ij[:, 0]] = values
    hi = lo + ij.max(axis=0) * dp
    return image, [lo[0] - dp / 2, hi[0] + dp / 2, lo[1] - dp / 2, hi[1] + dp / 2]


def draw_figure(heart: Heart, het: Heterogeneity, out: Path) -> None:
    """Three fields (columns) on a long-axis and a short-axis slice (rows), saved as PNG."""
    z = heart.positions[:, 2]
    levels = np.unique(np.round(z, 3))  # the lattice's z levels, mm
    # The short-axis level with the most scar particles, so the scar shape is visible.
    z_scar = float(max(levels, key=lambda v: int(het.scar[np.abs(z - v) < 0.25 * heart.dp].sum())))
    slices = [
        ("long-axis slice y = 0", slab(heart, 1, 0.0), (0, 2)),
        (f"short-axis slice z = {z_scar:.0f} mm (most scar)", slab(heart, 2, z_scar), (0, 1)),
    ]
    span = 0.2  # colour range 1 ± span: about 2.5 standard deviations of ξ_h ξ at ξ_h = 0.3
    fields = [
        ("diffusion scale $c_i = 1 + \\xi_h\\xi_i$", het.diffusion_scale, "RdBu_r"),
        ("gating scale $1 + \\xi_h\\xi'_i$", het.gate_scale, "PuOr_r"),
        ("scar (red)", het.scar.astype(float), ListedColormap(["#d0d0d0", "#b2182b"])),
    ]
    layout = ConstrainedLayoutEngine(w_pad=0.12, wspace=0.06)  # room for the colourbars
    fig, axes = plt.subplots(2, 3, figsize=(12.5, 7.6), layout=layout)
    for row, (where, mask, (i, j)) in enumerate(slices):
        p = heart.positions[mask][:, [i, j]]
        for col, (name, values, cmap) in enumerate(fields):
            ax = axes[row, col]
            image, extent = tiles(p, values[mask], heart.dp)
            scar_panel = col == 2
            im = ax.imshow(
                image,
                origin="lower",
                extent=extent,
                cmap=cmap,
                interpolation="nearest",
                vmin=0.0 if scar_panel else 1 - span,
                vmax=1.0 if scar_panel else 1 + span,
            )
            if not scar_panel:
                fig.colorbar(im, ax=ax, shrink=0.8, extend="both")
            ax.set_title(f"{name}\n{where}", fontsize=10)
            ax.set_xlabel("xyz"[i] + " (mm)")
            ax.set_ylabel("xyz"[j] + " (mm)")
    fig.suptitle(
        f"Perlin heterogeneity on make_heart(1, seed=0, dp=2): ξ_h = {XI_H}, p_scar = {P_SCAR} "
        f"(by volume), block {DEFAULT_BLOCK_SIZE:g} mm, scar block {DEFAULT_SCAR_BLOCK_SIZE:g} mm,"
        f" rng = {SEED}",
        fontsize=10.5,
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)


def noise_statistics(rng: np.random.Generator) -> list[tuple[str, str]]:
    """One-point and two-point statistics of ξ on a large random cloud (block = 1 unit)."""
    n = 400_000
    x = rng.uniform(-2000.0, 2000.0, (n, 3))
    e = rng.normal(size=(n, 3))
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    xi = perlin_noise(x, 1.0, seed=1)
    rows = [
        ("ξ mean (4·10⁵ points)", f"{xi.mean():+.4f}"),
        ("ξ standard deviation", f"{xi.std():.3f}"),
        (
            "max of abs(ξ) sampled; its 99.9 % quantile",
            f"{np.abs(xi).max():.3f}; {np.quantile(np.abs(xi), 0.999):.3f}",
        ),
    ]
    lags = np.arange(0.05, 1.01, 0.05)
    r = np.array([np.corrcoef(xi, perlin_noise(x + h * e, 1.0, 1))[0, 1] for h in lags])
    i = int(np.flatnonzero(r < 0.5)[0])
    half = np.interp(0.5, [r[i], r[i - 1]], [lags[i], lags[i - 1]])
    zero = np.interp(0.0, [r[r < 0][0], r[r >= 0][-1]], [lags[r < 0][0], lags[r >= 0][-1]])
    r_at = {h: np.corrcoef(xi, perlin_noise(x + h * e, 1.0, 1))[0, 1] for h in (0.25, 1.0, 2.0)}
    rows += [
        (
            "correlation at lag 0.25 / 1 / 2 blocks",
            " / ".join(f"{r_at[h]:.3f}" for h in (0.25, 1.0, 2.0)),
        ),
        ("lag where correlation = 0.5; = 0 (blocks)", f"{half:.2f}; {zero:.2f}"),
    ]
    return rows


def heart_statistics(heart: Heart, draws: int = 20) -> list[tuple[str, str]]:
    """Field statistics over ``draws`` rng seeds on the heart (ξ_h = XI_H)."""
    x = heart.positions
    pairs = cKDTree(x).query_pairs(1.01 * heart.dp, output_type="ndarray")
    mean_c, std_c, min_c, r_dg, r_ds, frac, patches = [], [], [], [], [], [], []
    for seed in range(draws):
        het = make_heterogeneity(x, XI_H, P_SCAR, seed, volume=heart.volume)
        c, g = het.diffusion_scale, het.gate_scale
        mean_c.append(c.mean())
        std_c.append(c.std() / XI_H)
        min_c.append(min(c.min(), g.min()))
        xi_s = perlin_noise(x, het.scar_block_size, het.seeds[2])
        r_dg.append(np.corrcoef(c, g)[0, 1])
        r_ds.append(np.corrcoef(c, xi_s)[0, 1])
        frac.append(het.scar_fraction(heart.volume))
        patches.append(patches_holding(het.scar, pairs, 0.9))
    mean_c_, std_c_ = np.array(mean_c), np.array(std_c)
    one_particle = heart.dp**3 / heart.total_volume
    return [
        ("mean c (mean ± sd over draws)", f"{mean_c_.mean():.4f} ± {mean_c_.std():.4f}"),
        ("std(c)/ξ_h (range over draws)", f"{std_c_.min():.3f} – {std_c_.max():.3f}"),
        ("min over draws of min(c, gate)", f"{min(min_c):.3f} (bound 1 − ξ_h = {1 - XI_H:.1f})"),
        ("Pearson r diffusion–gate (mean ± sd)", f"{np.mean(r_dg):+.3f} ± {np.std(r_dg):.3f}"),
        ("Pearson r diffusion–scar noise", f"{np.mean(r_ds):+.3f} ± {np.std(r_ds):.3f}"),
        (
            "scar volume fraction − p_scar (largest)",
            f"{max(f - P_SCAR for f in frac):.1e} (one particle = {one_particle:.1e})",
        ),
        (
            "scar patches holding 90 % of the scar",
            f"{np.mean(patches):.1f} ({min(patches)}–{max(patches)})",
        ),
    ]


def patches_holding(mask: NDArray[np.bool_], pairs: NDArray[np.intp], share: float) -> int:
    """Fewest face-connected scar patches that hold ``share`` of the scar particles."""
    idx = np.flatnonzero(mask)
    local = np.full(mask.size, -1)
    local[idx] = np.arange(idx.size)
    inside = pairs[mask[pairs[:, 0]] & mask[pairs[:, 1]]]
    graph = sp.coo_matrix(
        (np.ones(len(inside)), (local[inside[:, 0]], local[inside[:, 1]])),
        shape=(idx.size, idx.size),
    )
    _, labels = connected_components(graph, directed=False)
    sizes = np.sort(np.bincount(labels))[::-1]
    return int(np.searchsorted(np.cumsum(sizes) / sizes.sum(), share) + 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/figures/heterogeneity.png"))
    args = parser.parse_args()
    heart = make_heart(1, seed=0, dp=2.0)
    het = make_heterogeneity(heart.positions, XI_H, P_SCAR, SEED, volume=heart.volume)
    draw_figure(heart, het, args.out)
    rows = noise_statistics(np.random.default_rng(0))
    rows += heart_statistics(heart)
    print(
        f"heart: {heart.n_particles} particles, {heart.total_volume / 1000:.0f} mL; "
        f"ξ_h = {XI_H}, p_scar = {P_SCAR}; figure: {args.out}"
    )
    print("| quantity | measured |\n|---|---|")
    for name, value in rows:
        print(f"| {name} | {value} |")


if __name__ == "__main__":
    main()
