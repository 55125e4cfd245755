"""Figures of an evaluation report (issue 13.2), drawn from its rows (one per simulation).

- ``mae_by_category.png``: MAE of every simulation by ionic model × protocol (× scar), the
  mean predictor's MAE beside each (the paper's Fig. 5, with its baseline);
- ``mae_by_parameter.png``: MAE against each continuous Table 3 parameter (the paper's Fig. 6);
- ``mae_over_time.png``: MAE of every predicted frame over time, per simulation.

Every figure shows the mean predictor, so no number stands without its baseline.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mech2ep._atomic import atomic_path

#: Continuous Table 3 parameters plotted against the MAE: (row key, axis label).
CONTINUOUS = (
    ("d_iso", "D_iso (mm²/ms)"),
    ("d_ratio", "D ratio"),
    ("xi_h", "heterogeneity ξ_h"),
    ("p_scar", "scar fraction"),
    ("k_a", "passive stiffness k_a"),
    ("k_t", "active tension k_T"),
    ("young", "Young's modulus (kPa)"),
    ("dt_save", "Δt_save (ms)"),
)
MODEL_COLOURS = {"AP": "tab:blue", "FK": "tab:orange", "MS": "tab:green", "BOCF": "tab:red"}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    with atomic_path(path) as temp:
        fig.savefig(temp, dpi=100, format="png")
    _pyplot().close(fig)
    return path


def category_label(row: dict[str, Any]) -> str:
    """ "FK S1", "MS S1S2 scar", …"""
    return f"{row.get('model')} {row.get('protocol')}" + (" scar" if row.get("scar") else "")


def mae_by_category(rows: list[dict[str, Any]], path: str | Path) -> Path:
    """Per-simulation MAE (filled) and mean-predictor MAE (hollow) by category."""
    plt = _pyplot()
    labels = sorted({category_label(r) for r in rows})
    fig, ax = plt.subplots(figsize=(max(5.0, 1.1 * len(labels) + 2), 3.8))
    for k, label in enumerate(labels):
        members = [r for r in rows if category_label(r) == label]
        offsets = np.linspace(-0.12, 0.12, len(members)) if len(members) > 1 else [0.0]
        colour = MODEL_COLOURS.get(str(members[0].get("model")), "k")
        for dx, r in zip(offsets, members, strict=True):
            ax.plot(k + dx - 0.08, r["mae"], "o", color=colour, ms=6)
            ax.plot(k + dx + 0.08, r["mae_mean"], "o", mfc="none", color="0.4", ms=6)
        maes = [r["mae"] for r in members]
        ax.hlines(np.mean(maes), k - 0.3, k + 0.3, color=colour, lw=2)
    ax.plot([], [], "o", color="k", label="model (line: category mean)")
    ax.plot([], [], "o", mfc="none", color="0.4", label="mean predictor")
    ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right")
    ax.set_ylabel("MAE (normalised voltage)")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return _save(fig, Path(path))


def mae_by_parameter(rows: list[dict[str, Any]], path: str | Path) -> Path:
    """MAE against each continuous Table 3 parameter, coloured by ionic model; hollow grey
    markers are the mean predictor's MAE of the same simulation."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 4, figsize=(13.0, 5.6), sharey=True)
    for ax, (key, label) in zip(axes.ravel(), CONTINUOUS, strict=True):
        for r in rows:
            value = r.get(key)
            if value is None:
                continue
            colour = MODEL_COLOURS.get(str(r.get("model")), "k")
            marker = "s" if r.get("protocol") == "S1S2" else "o"
            ax.plot(value, r["mae"], marker, color=colour, ms=5)
            ax.plot(value, r["mae_mean"], marker, mfc="none", color="0.6", ms=5)
        ax.set_xlabel(label, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("MAE")
    handles = [
        plt.Line2D([], [], marker="o", ls="", color=c, label=m) for m, c in MODEL_COLOURS.items()
    ]
    handles += [
        plt.Line2D([], [], marker="o", ls="", color="k", label="S1 (focal)"),
        plt.Line2D([], [], marker="s", ls="", color="k", label="S1S2 (reentry)"),
        plt.Line2D([], [], marker="o", ls="", mfc="none", color="0.6", label="mean predictor"),
    ]
    fig.legend(handles=handles, loc="upper center", ncol=7, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    return _save(fig, Path(path))


def mae_over_time(rows: list[dict[str, Any]], path: str | Path) -> Path:
    """MAE of each predicted frame against frame number, one line per simulation."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 3.8))
    for r in rows:
        per_frame = r.get("per_frame_mae") or []
        colour = MODEL_COLOURS.get(str(r.get("model")), "k")
        style = "--" if r.get("protocol") == "S1S2" else "-"
        ax.plot(np.arange(len(per_frame)), per_frame, style, color=colour, lw=1,
                label=f"{category_label(r)} ({Path(str(r.get('store'))).name})")  # fmt: skip
    ax.set_xlabel("predicted frame")
    ax.set_ylabel("MAE")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    if len(rows) <= 12:
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return _save(fig, Path(path))


def write_figures(rows: list[dict[str, Any]], folder: str | Path) -> list[Path]:
    """All report figures into ``folder``; their paths."""
    out = Path(folder)
    return [
        mae_by_category(rows, out / "mae_by_category.png"),
        mae_by_parameter(rows, out / "mae_by_parameter.png"),
        mae_over_time(rows, out / "mae_over_time.png"),
    ]
