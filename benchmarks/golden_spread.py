"""How far the golden fingerprints move between machines and instruction sets, and how far a
real change moves them: the evidence for ``tests/golden.py``'s tolerances.

Runs the guard's fixed simulation, training and prediction (``tests/golden.py``) once per
variant, each in a fresh process:

- ``here``: this machine as it is;
- ``torch-avx2``, ``torch-scalar``: PyTorch's kernels as on an AVX2 part, or with no vector
  unit (``ATEN_CPU_CAPABILITY``);
- ``numpy-avx2``: NumPy's AVX-512 kernels off (``NPY_DISABLE_CPU_FEATURES``);
- ``as-avx2``: both, as an AVX2 machine would compute;
- ``k_t+0.1%``, ``lr+0.1%``, ``lr+10%``: active tension or learning rate higher: real
  changes, to show which of them the guard sees.

Each is compared with the committed record (taken on another machine) and with ``here``: the
largest |difference| of the strided samples, the difference of the mean |value|,
and the largest difference as a fraction of the tolerance (``used`` ≤ 1 passes).

    python benchmarks/golden_spread.py [--json benchmarks/results/golden_spread.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from golden import GOLDEN, TOLERANCES, machine  # noqa: E402

NO_AVX512_NUMPY = "X86_V4 AVX512_ICL AVX512_SPR"
VARIANTS: dict[str, tuple[dict[str, str], dict[str, float]]] = {
    "here": ({}, {}),
    "torch-avx2": ({"ATEN_CPU_CAPABILITY": "avx2"}, {}),
    "torch-scalar": ({"ATEN_CPU_CAPABILITY": "default"}, {}),
    "numpy-avx2": ({"NPY_DISABLE_CPU_FEATURES": NO_AVX512_NUMPY}, {}),
    "as-avx2": (
        {"ATEN_CPU_CAPABILITY": "avx2", "NPY_DISABLE_CPU_FEATURES": NO_AVX512_NUMPY},
        {},
    ),
    "k_t+0.1%": ({}, {"k_t": 100.1}),
    "lr+0.1%": ({}, {"lr": 1.001e-3}),
    "lr+10%": ({}, {"lr": 1.1e-3}),
}


def run_variant(env: dict[str, str], kwargs: dict[str, float]) -> dict:
    code = (
        "import json, sys, tempfile; from pathlib import Path; sys.path.insert(0, 'tests');"
        "from golden import compute\n"
        "with tempfile.TemporaryDirectory() as t:\n"
        f"    print(json.dumps(compute(Path(t), **{kwargs!r})))"
    )
    full_env = {**os.environ, "OMP_NUM_THREADS": "1", **env}
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=full_env, capture_output=True, text=True
    )
    if out.returncode != 0:
        raise SystemExit(f"variant {env} {kwargs} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def deviation(name: str, got: dict, want: dict) -> dict[str, float | bool]:
    """Largest |difference| of the strided samples and of the two means, and the largest
    fraction of the tolerance any of them uses (inf where the tolerance is 0 and they
    differ)."""
    atol, rtol = TOLERANCES[name]
    a = np.asarray([*got["sample"], got["mean"], got["mean_abs"]])
    b = np.asarray([*want["sample"], want["mean"], want["mean_abs"]])
    diff = np.abs(a - b)
    allowed = atol + rtol * np.abs(b)
    with np.errstate(divide="ignore", invalid="ignore"):
        used = np.where(diff == 0, 0.0, diff / allowed)
    return {
        "max_abs": float(diff[:-2].max()),
        "max_rel": float(np.max(diff[:-2] / np.maximum(np.abs(b[:-2]), 1e-30))),
        "mean_abs_d": float(diff[-1]),
        "used": float(used.max()),
        "same_bytes": got["sha256"] == want["sha256"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--json", type=Path, default=ROOT / "benchmarks" / "results" / "golden_spread.json"
    )
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS))
    args = parser.parse_args()
    recorded = json.loads(GOLDEN.read_text())
    fresh = {}
    for name in args.variants:
        env, kwargs = VARIANTS[name]
        print(f"running {name} ...", flush=True)
        fresh[name] = run_variant(env, kwargs)
    arrays = [k for k, v in recorded.items() if isinstance(v, dict)]
    rows = []
    for variant, result in fresh.items():
        for reference, want in (("record", recorded), ("here", fresh.get("here"))):
            if want is None or (reference == "here" and variant == "here"):
                continue
            for array in arrays:
                rows.append(
                    {
                        "variant": variant,
                        "against": reference,
                        "array": array,
                        **deviation(array, result[array], want[array]),
                    }
                )
    print(f"\nrecord: {recorded['machine']} (Python {recorded['python']}); here: {machine()}")
    print(
        f"{'variant':13s} {'against':7s} {'array':17s} {'max|d|':>9s} {'max rel':>9s} "
        f"{'|d| mean|v|':>11s} {'used':>9s} bytes"
    )
    for r in rows:
        print(
            f"{r['variant']:13s} {r['against']:7s} {r['array']:17s} {r['max_abs']:9.2e} "
            f"{r['max_rel']:9.2e} {r['mean_abs_d']:11.2e} {r['used']:9.3g} "
            f"{'same' if r['same_bytes'] else 'differ'}"
        )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "machine": machine(),
        "platform": platform.platform(),
        "record": recorded["machine"],
        "tolerances": TOLERANCES,
        "rows": rows,
    }
    args.json.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
