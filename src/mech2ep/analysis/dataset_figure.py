"""A figure of a dataset: histograms of the drawn parameters over its manifest rows.

``mech2ep dataset info --png`` writes it; one panel per parameter that
:func:`~mech2ep.data.spec.draw` draws, plus the ionic model and the material as bar charts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Final

from mech2ep._atomic import atomic_path
from mech2ep.data.build import read_manifest
from mech2ep.errors import Mech2epError

__all__ = ["DRAWN", "plot_parameter_histograms"]

#: Numerical parameters drawn per simulation (dotted keys of the manifest rows' ``parameters``).
DRAWN: Final = (
    "geometry.template",
    "geometry.n_deform",
    "geometry.sigma_deform",
    "geometry.theta_epi",
    "geometry.theta_endo",
    "electrophysiology.d_iso",
    "electrophysiology.d_ratio",
    "electrophysiology.xi_h",
    "electrophysiology.p_scar",
    "mechanics.k_a",
    "mechanics.k_t",
    "mechanics.young",
    "dt_save",
)
#: Categorical parameters, drawn as bar charts.
CATEGORIES: Final = ("electrophysiology.model", "mechanics.material")
#: Panels per row of the figure.
COLUMNS: Final = 5


def plot_parameter_histograms(out: str | Path, png: str | Path) -> Path:
    """Write a PNG of the histograms of the drawn parameters over a dataset's manifest rows.

    Parameters
    ----------
    out : the dataset directory or URL (``mech2ep dataset build --out``)
    png : output file, replaced atomically

    Returns
    -------
    Path
        The path written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_manifest(out)
    if not rows:
        raise Mech2epError(f"{out}: the manifest has no rows to plot")
    names = [*DRAWN, *CATEGORIES]
    cols = COLUMNS
    fig, axes = plt.subplots(
        (len(names) + cols - 1) // cols, cols, figsize=(3.2 * cols, 2.4 * 3), squeeze=False
    )
    for ax, name in zip(axes.flat, names, strict=False):
        values = [r["parameters"].get(name) for r in rows if r.get("parameters")]
        values = [v for v in values if v is not None]
        if values and isinstance(values[0], str):
            labels = sorted(set(values))
            ax.bar(labels, [values.count(v) for v in labels])
        else:
            ax.hist([float(v) for v in values], bins=min(20, max(5, len(values) // 5)))
        ax.set_title(name.split(".")[-1], fontsize=9)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(names) :]:
        ax.set_visible(False)
    fig.suptitle(f"{out}: {len(rows)} simulations")
    fig.tight_layout()
    path = Path(png)
    with atomic_path(path) as temp:
        fig.savefig(temp, dpi=90, format="png")
    plt.close(fig)
    return path
