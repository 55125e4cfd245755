"""Sparse direct factorisations of the FEM mechanics' symmetric tangent: SuperLU (SciPy,
always there) or Intel MKL PARDISO (where the optional ``mkl`` wheel is installed).

Both take the tangent's fixed sparsity pattern once (:class:`DirectSolver`), then factorise
new values on it (``factorize``) and solve with the last factorisation (``solve``). The
tangent is symmetric and quasi-definite near equilibrium (the augmented displacement–pressure
form of :mod:`mech2ep.fem.mechanics`):

* ``superlu``: the caller orders the unknowns (METIS nested dissection) and SuperLU factorises
  in that order without pivoting (``SymmetricMode``), retrying with partial pivoting and its
  own order where a pivot vanishes.
* ``pardiso``: PARDISO's real symmetric indefinite solver (``mtype = -2``: Bunch–Kaufman
  pivoting, METIS order of its own, two steps of iterative refinement), called through ctypes
  on ``libmkl_rt`` with MKL's sequential layer (one thread, no second OpenMP runtime); the
  symbolic analysis (phase 11) runs once per pattern, each factorisation is numeric only
  (phase 22). It was 4× faster than SuperLU per factorisation on the 34,532
  unknowns of a "low" heart (docs/benchmarks.md).

``LINEAR_SOLVERS`` names them; ``"auto"`` picks PARDISO where MKL loads, else SuperLU.
"""

from __future__ import annotations

import ctypes
import glob
import os
import sys
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from mech2ep.errors import Mech2epError

__all__ = ["LINEAR_SOLVERS", "DirectSolver", "mkl_library", "resolve_solver"]

LINEAR_SOLVERS = ("auto", "superlu", "pardiso")
_mkl: ctypes.CDLL | bool | None = False  # False: not looked for yet; None: absent
_MKL_THREADING_SEQUENTIAL = 1  # mkl_service.h


def mkl_library() -> ctypes.CDLL | None:
    """MKL's single dynamic library (``libmkl_rt``) from the ``mkl`` wheel of this Python
    environment or the system's loader path, or None where it is not installed."""
    global _mkl
    if _mkl is False:
        _mkl = None
        roots = os.environ.get("MKLROOT", "").split(os.pathsep)
        prefixes = dict.fromkeys([sys.prefix, sys.base_prefix, *roots])
        candidates = [
            path
            for prefix in prefixes
            if prefix
            for path in sorted(glob.glob(os.path.join(prefix, "lib", "libmkl_rt.so*")))
        ]
        candidates += ["libmkl_rt.so.2", "libmkl_rt.so"]
        for name in candidates:
            try:
                library = ctypes.CDLL(name)
                library.pardiso  # noqa: B018 - raises where the symbol is missing
            except (OSError, AttributeError):
                continue
            # sequential: MKL's default layer would load Intel's OpenMP runtime beside the
            # GNU one of PyTorch and SciPy's OpenBLAS, and the GNU layer needs a libgomp
            # that MKL may fail to find (a fatal exit); one thread is the target's case
            library.MKL_Set_Threading_Layer(ctypes.c_int(_MKL_THREADING_SEQUENTIAL))
            _mkl = library
            break
    return _mkl if isinstance(_mkl, ctypes.CDLL) else None


def resolve_solver(name: str) -> str:
    """``name`` with ``"auto"`` resolved; a one-line error for an unknown name or for
    ``"pardiso"`` without MKL."""
    if name not in LINEAR_SOLVERS:
        raise Mech2epError(
            f"linear_solver {name!r}: unknown; choose one of {', '.join(LINEAR_SOLVERS)}"
        )
    if name == "auto":
        return "pardiso" if mkl_library() is not None else "superlu"
    if name == "pardiso" and mkl_library() is None:
        raise Mech2epError(
            "linear_solver 'pardiso': Intel MKL is not installed "
            "(pip install 'mech2ep[pardiso]', x86-64 only), or choose 'superlu'"
        )
    return name


class DirectSolver:
    """Factorise symmetric matrices of one sparsity pattern (``pattern``: CSC, both triangles)
    with the solver ``name`` (``superlu`` or ``pardiso``)."""

    def __init__(self, name: str, pattern: sp.csc_matrix) -> None:
        self.name = resolve_solver(name)
        self._lu: Any = None
        self._pardiso: _Pardiso | None = None
        if self.name == "pardiso":
            self._pardiso = _Pardiso(pattern)

    @property
    def ready(self) -> bool:
        """Whether a factorisation is there to solve with."""
        if self._pardiso is not None:
            return self._pardiso.factorized
        return self._lu is not None

    def discard(self) -> None:
        """Forget the factorisation (the next solve needs a new one)."""
        self._lu = None
        if self._pardiso is not None:
            self._pardiso.factorized = False

    def factorize(self, matrix: sp.csc_matrix) -> None:
        """Factorise ``matrix`` (the pattern's indices, new values)."""
        if self._pardiso is not None:
            self._pardiso.factorize(matrix.data)
            return
        try:
            self._lu = spla.splu(
                matrix, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
            )
        except RuntimeError:  # a zero pivot: partial pivoting in SuperLU's own order
            self._lu = spla.splu(matrix)

    def solve(self, rhs: NDArray[np.float64]) -> NDArray[np.float64]:
        """The last factorisation's solution for ``rhs``."""
        if self._pardiso is not None:
            return self._pardiso.solve(rhs)
        return np.asarray(self._lu.solve(rhs))


class _Pardiso:
    """MKL PARDISO for one real symmetric indefinite pattern (upper triangle, 0-based CSR)."""

    def __init__(self, pattern: sp.csc_matrix) -> None:
        library = mkl_library()
        assert library is not None
        self._library = library
        n = pattern.shape[0]
        # The CSC of a symmetric matrix is the CSR of its transpose = itself: keep the
        # entries of the upper triangle (row ≤ column) of the CSR read.
        position = np.arange(1, pattern.nnz + 1, dtype=np.float64)  # 1-based: no zero dropped
        csr = sp.csr_matrix((position, pattern.indices, pattern.indptr), shape=pattern.shape)
        upper = sp.triu(csr, format="csr")
        upper.sort_indices()
        self._take = upper.data.astype(np.int64) - 1  # which entries of the pattern's data
        self._ia = upper.indptr.astype(np.int32)
        self._ja = upper.indices.astype(np.int32)
        self._n = n
        self._pt = (ctypes.c_void_p * 64)()
        self._iparm = (ctypes.c_int32 * 64)()
        self._mtype = ctypes.c_int32(-2)
        library.pardisoinit(self._pt, ctypes.byref(self._mtype), self._iparm)
        self._iparm[0] = 1  # iparm as set below, not all defaults
        self._iparm[1] = 2  # METIS nested dissection
        self._iparm[34] = 1  # zero-based indices
        self._values = np.zeros(len(self._ja))
        self.factorized = False
        self._call(11, self._values)  # symbolic analysis of the pattern

    def _call(
        self,
        phase: int,
        values: NDArray[np.float64],
        rhs: NDArray[np.float64] | None = None,
        out: NDArray[np.float64] | None = None,
    ) -> None:
        c_int = ctypes.c_int32
        one, zero = c_int(1), c_int(0)
        error = c_int(0)
        dummy = np.zeros(1)
        b = rhs if rhs is not None else dummy
        x = out if out is not None else dummy
        self._library.pardiso(
            self._pt,
            ctypes.byref(one),  # maxfct
            ctypes.byref(one),  # mnum
            ctypes.byref(self._mtype),
            ctypes.byref(c_int(phase)),
            ctypes.byref(c_int(self._n)),
            values.ctypes.data_as(ctypes.c_void_p),
            self._ia.ctypes.data_as(ctypes.c_void_p),
            self._ja.ctypes.data_as(ctypes.c_void_p),
            ctypes.c_void_p(),  # perm: not given
            ctypes.byref(one),  # nrhs
            self._iparm,
            ctypes.byref(zero),  # msglvl
            b.ctypes.data_as(ctypes.c_void_p),
            x.ctypes.data_as(ctypes.c_void_p),
            ctypes.byref(error),
        )
        if error.value != 0:
            raise Mech2epError(f"mechanics: PARDISO phase {phase} failed with error {error.value}")

    def factorize(self, data: NDArray[np.float64]) -> None:
        self._values = np.ascontiguousarray(data[self._take], dtype=np.float64)
        self._call(22, self._values)
        self.factorized = True

    def solve(self, rhs: NDArray[np.float64]) -> NDArray[np.float64]:
        b = np.ascontiguousarray(rhs, dtype=np.float64)
        x = np.zeros(self._n)
        self._call(33, self._values, b, x)
        return x

    def __del__(self) -> None:
        try:
            self._call(-1, self._values)  # release PARDISO's memory
        except Exception:
            pass
