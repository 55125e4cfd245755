"""Fuzzing the readers (issue 15.5): whatever the bytes or values, every reader either loads or
raises the package's one error type (:class:`Mech2epError`), never another exception.

50 examples per reader in the default suite; ``-m slow`` runs 1,000 each (the result is in
docs/reliability.md).
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from mech2ep.data.spec import load_spec, parse_spec
from mech2ep.errors import Mech2epError
from mech2ep.geometry.surface import read_surface
from mech2ep.nn.inputs import read_motion
from mech2ep.sim.config import SimulationConfig

DEFAULT, SLOW = 50, 1000


def loads_or_refuses(read: Callable[[], Any]) -> None:
    """The property: ``read()`` returns, or raises Mech2epError (any other exception fails)."""
    try:
        read()
    except Mech2epError as exc:
        assert str(exc) and "\n" not in str(exc), repr(exc)


def in_temp(name: str, content: bytes, read: Callable[[Path], Any]) -> None:
    """Write ``content`` to a fresh temporary file ``name`` and check ``read`` on it."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / name
        path.write_bytes(content)
        loads_or_refuses(lambda: read(path))


# --- strategies ---------------------------------------------------------------------------

scalars = (
    st.none() | st.booleans() | st.integers(-(10**6), 10**6) | st.floats() | st.text(max_size=8)
)
keys = st.sampled_from(
    ["seed", "duration", "dt_save", "geometry", "electrophysiology", "mechanics", "dp",
     "template", "model", "protocol", "d_iso", "n", "scar", "templates", "k_t", "fixed",
     "models", "protocols", "xi_h", "material", "x"]
)  # fmt: skip
documents = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(keys, inner, max_size=5),
    max_leaves=12,
)
dtypes = st.sampled_from([np.float32, np.float64, np.int32, np.uint8, np.bool_, np.complex64])
arrays = hnp.arrays(dtypes, hnp.array_shapes(min_dims=0, max_dims=4, max_side=8))
motion_like = st.builds(
    lambda t, n, scale, nan: _motion(t, n, scale, nan),
    st.integers(0, 9),
    st.integers(0, 40),
    st.sampled_from([1e-3, 1.0, 50.0, 1e6]),
    st.booleans(),
)


def _motion(t: int, n: int, scale: float, nan: bool) -> np.ndarray:
    x = np.random.default_rng(t * 100 + n).uniform(0, scale, size=(t, n, 3))
    if nan and x.size:
        x.flat[0] = np.nan
    return x


def _yaml_text(data: Any) -> bytes:
    return yaml.safe_dump(data).encode()


def _fuzz(examples: int) -> Callable[[Callable[..., None]], Callable[..., None]]:
    return settings(
        max_examples=examples,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
        database=None,
    )


# --- the readers --------------------------------------------------------------------------


def _npz(arrays_by_key: dict[str, np.ndarray]) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "motion.npz"
        np.savez(path, **arrays_by_key)
        loads_or_refuses(lambda: read_motion(path))


def check_npz_values(data: st.DataObject) -> None:
    key = data.draw(st.sampled_from(["positions", "time", "voltage", "pos"]))
    value = data.draw(motion_like | arrays)
    extra = data.draw(
        st.dictionaries(st.sampled_from(["time", "voltage", "fiber"]), arrays, max_size=2)
    )
    _npz({key: value, **{k: v for k, v in extra.items() if k != key}})


def check_npz_bytes(content: bytes) -> None:
    in_temp("motion.npz", content, read_motion)


def check_vtu_dir(counts: list[int], garbage: bool) -> None:
    """Frames of different point counts, one of them perhaps broken. (At least one point per
    frame: VTK's own writer crashes on an empty unstructured grid, before any reader runs.)"""
    import pyvista as pv

    with tempfile.TemporaryDirectory() as folder:
        for k, n in enumerate(counts):
            path = Path(folder) / f"frame_{k:03d}.vtu"
            if garbage and k == len(counts) // 2:
                path.write_bytes(b"<VTKFile type='UnstructuredGrid'> broken")
                continue
            points = np.arange(3 * n, dtype=np.float32).reshape(n, 3) * 3.0
            pv.PolyData(points).cast_to_unstructured_grid().save(path)
        loads_or_refuses(lambda: read_motion(folder))


def check_pvd(text: str) -> None:
    in_temp("motion.pvd", text.encode(), read_motion)


def check_simulation_yaml(document: Any) -> None:
    in_temp("sim.yaml", _yaml_text(document), SimulationConfig.from_sources)


@example(content=b"?")  # a key that is not a name (None) raised TypeError in the 1,000 run
def check_yaml_bytes(content: bytes) -> None:
    in_temp("sim.yaml", content, SimulationConfig.from_sources)


def check_spec(document: Any) -> None:
    loads_or_refuses(lambda: parse_spec(document) if isinstance(document, dict) else None)
    in_temp("spec.yaml", _yaml_text(document), load_spec)


def check_surface(suffix: str, content: bytes) -> None:
    in_temp(f"surface{suffix}", content, read_surface)


SURFACE_BYTES = st.binary(max_size=600) | st.sampled_from(
    [
        b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n",
        b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n0\n1\n",
        b"<?xml version='1.0'?><VTKFile type='PolyData'><PolyData><Piece NumberOfPoints='3'>",
    ]
)

FRAME_COUNTS = st.lists(st.integers(1, 12), min_size=0, max_size=8)
SUFFIXES = st.sampled_from([".stl", ".obj", ".ply", ".vtp", ".vtk"])
READERS: dict[str, tuple[Callable[..., None], Any]] = {
    "npz-values": (check_npz_values, (st.data(),)),
    "npz-bytes": (check_npz_bytes, (st.binary(max_size=400),)),
    "vtu-dir": (check_vtu_dir, (FRAME_COUNTS, st.booleans())),
    "pvd": (check_pvd, (st.text(max_size=300) | st.just("<VTKFile type='Collection'><Collection>"
                                                       "<DataSet timestep='0' file='a.vtu'/>"
                                                       "</Collection></VTKFile>"),)),
    "simulation-yaml": (check_simulation_yaml, (documents,)),
    "yaml-bytes": (check_yaml_bytes, (st.binary(max_size=300),)),
    "dataset-spec": (check_spec, (documents,)),
    "surface": (check_surface, (SUFFIXES, SURFACE_BYTES)),
}  # fmt: skip


def _run(name: str, examples: int) -> None:
    check, strategies = READERS[name]
    given(*strategies)(_fuzz(examples)(check))()


@pytest.mark.parametrize("name", sorted(READERS))
def test_reader_loads_or_refuses(name: str) -> None:
    _run(name, DEFAULT)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(READERS))
def test_reader_loads_or_refuses_at_length(name: str) -> None:
    _run(name, SLOW)
