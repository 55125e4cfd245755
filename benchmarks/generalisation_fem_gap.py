"""Issue 33 part 1, the factor study's third round: what the SPH → FEM gap is made of.

Two kinds of test, both with the shipped model and nothing trained:

* **the input changed, the simulation not** (``input_tests``): the motion of a store turned
  into what another simulator or resolution would give — FEM motion scaled towards the SPH's
  amplitude, its rigid part removed; SPH particles thinned to the FEM's node spacing; SPH
  motion carried to the FEM's nodes and FEM motion to the SPH's particles (inverse-distance
  weights of the 4 nearest points at rest, truth carried alike);
* **one physical setting changed** (``VARIANTS``): the FEM on SPH heart t9-s4201's own surface
  (very-low 6 mm and low 3 mm, LV, 500 ms; at 3 mm also RV, and LV on the FEM's generated
  heart 0) with the SPH's elastic base, its drag of the
  surroundings and viscosity, or a tenfold drag; the SPH on the same heart with less drag.

Every store is also described by the **locality of its motion**: per frame with at least 5 %
of the tissue excited (V > 0.5) and 5 % at rest (V < 0.1), the mean frame step of the resting
points over that of the excited points (1: the whole heart moves alike; SPH 0.45), and the
correlation over points of step length with V. Scores over frames ≤ 500 ms, as the factor
study's (``score_simulation``; the mean predictor is the shipped model's training mean).

    python benchmarks/generalisation.py --experiment fem-gap   # ~25 min on two cores, resumable
"""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path
from typing import Any

import numpy as np

from generalisation import MODEL, SPH_CASES, mech2ep, sph_surface, write_result

#: frames scored (ms), as the factor study's common window
UNTIL_MS = 500.0
#: the SPH heart every variant runs on (template 9 seed 4201) and its site
HEART = 0
SITE = "LV"
#: the FEM's flags for the SPH's base, the SPH solid's drag and viscosity, and ten times the drag
ELASTIC = ("--boundary", "elastic")
SPH_DAMPING = ("--drag", "0.3", "--viscosity", "10")
TENFOLD_DRAG = ("--drag", "3", "--viscosity", "10")
#: physical variants: (name, simulator, resolution or None, flags); a FEM name ending "-RV" is
#: paced from the RV, one ending "-heart0" runs on the FEM's own generated heart 0
VARIANTS: tuple[tuple[str, str, str | None, tuple[str, ...]], ...] = (
    ("fem-paper", "fem", "very-low", ()),
    ("fem-elastic", "fem", "very-low", ELASTIC),
    ("fem-drag", "fem", "very-low", SPH_DAMPING),
    ("fem-elastic+drag", "fem", "very-low", ELASTIC + SPH_DAMPING),
    ("fem-elastic+drag3", "fem", "very-low", ELASTIC + TENFOLD_DRAG),
    ("fem-paper", "fem", "low", ()),
    ("fem-drag", "fem", "low", SPH_DAMPING),
    ("fem-elastic+drag", "fem", "low", ELASTIC + SPH_DAMPING),
    ("fem-elastic+drag3", "fem", "low", ELASTIC + TENFOLD_DRAG),
    ("fem-paper-RV", "fem", "low", ()),
    ("fem-elastic+drag-RV", "fem", "low", ELASTIC + SPH_DAMPING),
    ("fem-paper-heart0", "fem", "low", ()),
    ("fem-elastic+drag-heart0", "fem", "low", ELASTIC + SPH_DAMPING),
    ("sph", "sph", None, ()),
    ("sph-drag0.1", "sph", None, ("mechanics.drag", "0.1")),
    ("sph-drag0.03", "sph", None, ("mechanics.drag", "0.03")),
    ("sph-drag0.01", "sph", None, ("mechanics.drag", "0.01")),
)
#: spacing of the FEM's surface per resolution, mm
SPACING_MM = {"very-low": 6.0, "low": 3.0}


def variant_store(root: Path, name: str, resolution: str | None) -> Path:
    return root / "fem-gap" / (f"{name}-{resolution}.zarr" if resolution else f"{name}.zarr")


def simulate_variant(root: Path, name: str, kind: str, resolution: str | None,
                     flags: tuple[str, ...]) -> Path:  # fmt: skip
    """The variant's store, simulated unless it exists."""
    out = variant_store(root, name, resolution)
    if out.exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    template, seed = SPH_CASES[HEART]
    if kind == "fem":
        assert resolution is not None
        # "-RV": paced from the RV; "-heart0": the FEM's own generated heart 0, not the surface
        heart = (
            ["--seed", "0"]
            if name.endswith("-heart0")
            else ["--surface", str(sph_surface(root, HEART, SPACING_MM[resolution]))]
        )
        site = "RV" if name.endswith("-RV") else SITE
        command = [mech2ep(), "fem", "simulate", *heart, "--resolution", resolution,
                   "--site", site, "--duration", f"{UNTIL_MS:g}", "--dt-save", "20",
                   *flags, "--out", str(out)]  # fmt: skip
    else:
        command = [mech2ep(), "simulate", "--template", str(template), "--seed", str(seed),
                   "--dp", "3", "--model", "AP", "--duration", "800", "--dt-save", "20",
                   "--out", str(out)]  # fmt: skip
        if flags:
            config = out.with_suffix(".yaml")
            key, value = flags[0].split(".")[1], float(flags[1])
            config.write_text(f"mechanics:\n  {key}: {value}\n")
            command[-2:-2] = ["--config", str(config)]
    print("simulating", out.name, flush=True)
    log = out.with_suffix(".log")
    with open(log, "w") as handle:
        subprocess.run(command, check=True, stdout=handle, stderr=subprocess.STDOUT)
    return out


def locality(positions: np.ndarray, voltage: np.ndarray) -> dict[str, float]:
    """How local the motion is: resting over excited mean frame step, and the correlation over
    points of step length with V, averaged over frames with both kinds of tissue."""
    step = np.linalg.norm(np.diff(positions, axis=0), axis=2)
    v = voltage[1:]
    ratio, corr = [], []
    for k in range(len(step)):
        excited, resting = v[k] > 0.5, v[k] < 0.1
        if excited.mean() < 0.05 or resting.mean() < 0.05:
            continue
        ratio.append(step[k][resting].mean() / step[k][excited].mean())
        corr.append(np.corrcoef(step[k], v[k])[0, 1])
    return {
        "rest_over_excited": float(np.mean(ratio)) if ratio else float("nan"),
        "step_voltage_r": float(np.mean(corr)) if corr else float("nan"),
        "mean_step_mm": float(step.mean()),
        "peak_displacement_mm": float(np.linalg.norm(positions - positions[:1], axis=2).max()),
    }


def without_rigid(positions: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """Each frame with its best-fit rigid motion from rest removed (Kabsch)."""
    out = np.empty_like(positions)
    c0 = rest.mean(axis=0)
    for t, x in enumerate(positions):
        c = x.mean(axis=0)
        u, _, vt = np.linalg.svd((rest - c0).T @ (x - c))
        d = np.sign(np.linalg.det(vt.T @ u.T))
        rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
        out[t] = (x - c) @ rotation + c0
    return out


def carry(rest: np.ndarray, positions: np.ndarray, voltage: np.ndarray,
          to: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Motion and voltage carried to the points ``to`` (at rest) as ``predict --points`` carries
    motion (:class:`~mech2ep.data.query.QueryMap`, its 4 nearest points at rest), the voltage
    by the same weights."""
    from mech2ep.data.query import QueryMap

    follow = QueryMap.build(to, rest, neighbours=4, check_outside=False)
    moved = np.stack([follow.positions(rest, frame) for frame in positions])
    carried = np.einsum("pk,tpk->tp", follow.weights, voltage[:, follow.neighbours])
    hit = follow.same >= 0
    carried[:, hit] = voltage[:, follow.same[hit]]
    return moved, carried


def thinned(rest: np.ndarray, spacing: float) -> np.ndarray:
    """One point per cell of a grid of ``spacing`` mm (the first in storage order)."""
    _, keep = np.unique(np.floor(rest / spacing).astype(np.int64), axis=0, return_index=True)
    return np.sort(keep)


class Scorer:
    """The shipped model's prediction of a motion, scored over frames ≤ UNTIL_MS."""

    def __init__(self) -> None:
        import mech2ep.nn
        from mech2ep.nn.checkpoint import read_checkpoint

        self.model = mech2ep.nn.load(MODEL, backend="dense")
        self.mean = float(read_checkpoint(MODEL)["data"]["target_mean"])

    def __call__(self, positions: np.ndarray, voltage: np.ndarray, time: np.ndarray,
                 rest: np.ndarray) -> dict[str, float]:  # fmt: skip
        from mech2ep.analysis.metrics import score_simulation

        guess = self.model.predict(positions.astype(np.float32), time=time).astype(np.float64)
        early = time <= UNTIL_MS + 1e-6
        s = score_simulation(voltage[early], guess[early], time[early], rest, self.mean)
        return {
            "points": int(voltage.shape[1]),
            "mae": s.mae,
            "mae_mean": s.mae_mean,
            "ratio": s.mae / s.mae_mean,
            "activation_r": s.activation_correlation,
        }


def read(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from mech2ep.data.store import open_store

    store = open_store(path)
    return (
        store.positions().astype(np.float64),
        store.voltage().astype(np.float64),
        np.asarray(store.time, dtype=np.float64),
        np.asarray(store.reference("positions"), dtype=np.float64),
    )


def input_tests(root: Path, score: Scorer) -> list[dict[str, Any]]:
    """The input-changed tests on the three SPH reference hearts and the FEM on their surfaces
    (the factor study's ``geometry`` stores), and on the low FEM case of heart t9-s4201."""
    rows: list[dict[str, Any]] = []

    def add(test: str, case: str, result: dict[str, float], **extra: Any) -> None:
        rows.append({"test": test, "case": case, **result, **extra})
        print(f"{test:34s} {case:28s} ratio {result['ratio']:.2f} r {result['activation_r']:.2f}",
              flush=True)  # fmt: skip

    low = variant_store(root, "fem-paper", "low")
    for heart, (template, seed) in enumerate(SPH_CASES):
        name = f"t{template}-s{seed}"
        xs, vs, ts, rs = read(root / "sph" / f"{name}.zarr")
        add("as simulated", f"SPH {name}", score(xs, vs, ts, rs), **locality(xs, vs))
        for spacing in (4.5, 6.0):
            keep = thinned(rs, spacing)
            add(f"SPH thinned to {spacing:g} mm", f"SPH {name}",
                score(xs[:, keep], vs[:, keep], ts, rs[keep]))  # fmt: skip
        for s in (0.5, 0.35):
            add(f"amplitude × {s:g}", f"SPH {name}", score(rs + s * (xs - rs), vs, ts, rs))
        for site in ("LV", "RV", "septum"):
            path = root / "fem-factors" / "geometry" / f"{site}-very-low-s{heart}.zarr"
            xf, vf, tf, rf = read(path)
            case = f"FEM {site} very-low on {name}"
            add("as simulated", case, score(xf, vf, tf, rf), **locality(xf, vf))
            for s in (0.5, 0.35):
                add(f"amplitude × {s:g}", case, score(rf + s * (xf - rf), vf, tf, rf))
            add("rigid motion removed", case, score(without_rigid(xf, rf), vf, tf, rf))
            x, v = carry(rf, xf, vf, rs)
            add("FEM motion at the SPH particles", case, score(x, v, tf, rs))
        if heart == HEART and low.exists():
            xf, vf, tf, rf = read(low)
            case = f"FEM LV low on {name}"
            add("as simulated", case, score(xf, vf, tf, rf), **locality(xf, vf))
            add("rigid motion removed", case, score(without_rigid(xf, rf), vf, tf, rf))
            x, v = carry(rf, xf, vf, rs)
            add("FEM motion at the SPH particles", case, score(x, v, tf, rs))
            x, v = carry(rs, xs, vs, rf)
            add("SPH motion at the FEM nodes", f"SPH {name} at FEM LV low", score(x, v, ts, rf))
    return rows


def experiment_fem_gap(args: Any) -> None:
    root = Path(args.root)
    score = Scorer()
    variants = []
    for name, kind, resolution, flags in VARIANTS:
        path = simulate_variant(root, name, kind, resolution, flags) if args.simulate else None
        path = path or variant_store(root, name, resolution)
        if not path.exists():
            continue
        x, v, t, rest = read(path)
        row = {"variant": name, "resolution": resolution or "dp 3", "store": str(path),
               **score(x, v, t, rest), **locality(x, v)}  # fmt: skip
        variants.append(row)
        print(f"{name:20s} {row['resolution']:9s} ratio {row['ratio']:.2f} "
              f"r {row['activation_r']:.2f} rest/excited {row['rest_over_excited']:.2f}",
              flush=True)  # fmt: skip
    tests = input_tests(root, score)
    result = {
        "experiment": "fem-gap",
        "issue": 33,
        "model": MODEL,
        "until_ms": UNTIL_MS,
        "heart": "t{}-s{}".format(*SPH_CASES[HEART]),
        "variants": variants,
        "input_tests": tests,
        "machine": platform.processor() or platform.machine(),
    }
    print(variant_table(variants))
    write_result(result, args.json)


def variant_table(rows: list[dict[str, Any]]) -> str:
    lines = ["| variant | resolution | MAE | mean predictor | ratio | activation r "
             "| resting / excited step | r(step, V) | mean step mm | peak mm |",
             "|" + "---|" * 10]  # fmt: skip
    for r in rows:
        lines.append(
            f"| {r['variant']} | {r['resolution']} | {r['mae']:.3f} | {r['mae_mean']:.3f} "
            f"| {r['ratio']:.2f} | {r['activation_r']:.2f} | {r['rest_over_excited']:.2f} "
            f"| {r['step_voltage_r']:.2f} | {r['mean_step_mm']:.2f} "
            f"| {r['peak_displacement_mm']:.1f} |"
        )
    return "\n".join(lines)
