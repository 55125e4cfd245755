"""The refactoring guard: a fixed simulation, training run and prediction give the recorded
fingerprints (``tests/golden.py``).

By default to the tolerances of ``golden.TOLERANCES`` on any machine: they are 5-10x the
spread measured between machines and instruction sets (``benchmarks/golden_spread.py``;
docs/benchmarks.md). The byte-for-byte comparison is an opt-in for refactoring on one
machine (``make golden-record`` before the change, ``make golden-exact`` after;
docs/architecture.md): no comparison depends on the CPU's brand string.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from golden import TOLERANCES, compare, compute, exact_requested, fingerprint, golden_file

RECORDED = json.loads(golden_file().read_text())
ARRAYS = [k for k, v in RECORDED.items() if isinstance(v, dict)]


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory) -> dict:
    return compute(tmp_path_factory.mktemp("golden"))


@pytest.mark.parametrize("name", ARRAYS)
def test_fingerprint_unchanged(fresh: dict, name: str) -> None:
    problems = compare(name, RECORDED[name], fresh[name], exact=exact_requested())
    assert not problems, f"{problems} (recorded on {RECORDED['machine']}, here {fresh['machine']})"


def test_every_recorded_array_has_a_stated_tolerance() -> None:
    """The record holds the store's arrays, the losses and the prediction, and each has a
    tolerance: an array recorded without one (or a tolerance for nothing) fails here."""
    assert set(ARRAYS) == set(TOLERANCES)


def _record(values: np.ndarray, machine: str) -> dict:
    return {"machine": machine, "positions": fingerprint(values)}


def test_a_record_from_another_machine_of_the_same_brand_passes_to_the_tolerance() -> None:
    """The issue's case: the machine string matches, the bytes come from elsewhere (values
    moved by the measured cross-machine spread). The default comparison passes; the exact
    one, asked for, fails."""
    rng = np.random.default_rng(0)
    here = rng.normal(0.0, 30.0, (13, 50, 3)).astype(np.float32)
    elsewhere = here + np.float32(3.8e-6) * rng.choice([-1, 1], here.shape).astype(np.float32)
    want, got = _record(elsewhere, "Linux x86_64 AMD EPYC"), _record(here, "Linux x86_64 AMD EPYC")
    assert want["positions"]["sha256"] != got["positions"]["sha256"]
    assert compare("frames/positions", want["positions"], got["positions"], exact=False) == []
    assert compare("frames/positions", want["positions"], got["positions"], exact=True)


def test_a_change_beyond_the_tolerance_fails_wherever_it_is() -> None:
    """One sample moved by 10x the positions' tolerance, or a mean shifted, or a shape
    changed: each is reported, whatever the machine strings say."""
    rng = np.random.default_rng(1)
    values = rng.normal(0.0, 30.0, 4096)
    want = fingerprint(values)
    moved = copy.deepcopy(want)
    moved["sample"][7] += 10 * TOLERANCES["frames/positions"][0]
    assert any("sample 7" in p for p in compare("frames/positions", want, moved, exact=False))
    shifted = fingerprint(values + 1e-3)
    assert any("mean" in p for p in compare("frames/positions", want, shifted, exact=False))
    assert compare("frames/positions", want, fingerprint(values[:-1]), exact=False)


def test_the_exact_comparison_is_opt_in(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("MECH2EP_GOLDEN_EXACT", raising=False)
    assert exact_requested() is False
    for value, expected in (("1", True), ("yes", True), ("0", False), ("", False)):
        monkeypatch.setenv("MECH2EP_GOLDEN_EXACT", value)
        assert exact_requested() is expected
