"""The compiled C of a templated network bound to its graph and element types (ctypes):
:class:`CNetwork`, :func:`load_network`."""

from __future__ import annotations

import ctypes
import shutil
import tempfile
from collections.abc import Sequence
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np

from ..build import STRICT_FLAGS, compile_c, is_verified
from ..casadi_export import ExportError
from ..codegen import check_steps
from .c_code import _NET_STATUS, GeneratedNetworkC, generate_network_c
from .elements import NetworkTemplate
from .network import Network

__all__ = ["CNetwork", "load_network"]


_NET_METHODS = {"rk4": 0, "implicit": 1, "rosenbrock": 2}


class CNetwork:
    """The compiled C of a :class:`NetworkTemplate` bound to a :class:`Graph` and the element
    types of a :class:`Network` (ctypes)."""

    def __init__(self, gen: GeneratedNetworkC, library: Path, net: Network) -> None:
        self.gen, self.library, self.network = gen, library, net
        lib = ctypes.CDLL(str(library))
        pre = gen.prefix
        dp, lp, ip = (
            ctypes.POINTER(ctypes.c_double),
            ctypes.POINTER(ctypes.c_long),
            ctypes.POINTER(ctypes.c_int),
        )
        graph = [ctypes.c_long, ctypes.c_long, ip, ip, ip, ip]  # N, M, head, tail, node/edge types
        self._fn = {}
        for name, args, res in (
            ("work_size", [ctypes.c_long, ctypes.c_long], ctypes.c_ulong),
            ("n_states", [ctypes.c_long, ctypes.c_long, ip, ip], ctypes.c_long),
            ("rhs", [*graph, dp, dp, dp, ctypes.c_void_p], ctypes.c_int),
            ("hamiltonian", [*graph, dp, dp, ctypes.c_void_p], ctypes.c_double),
            ("jac_nnz", graph, ctypes.c_long),
            ("jac_pattern", [*graph, lp, lp, ctypes.c_void_p], ctypes.c_int),
            ("jac_values", [*graph, dp, dp, dp, ctypes.c_void_p], ctypes.c_int),
            (
                "integrate_adaptive",
                [
                    *graph,
                    *[ctypes.c_double] * 4,
                    dp,
                    dp,
                    dp,
                    ctypes.c_void_p,
                    lp,
                ],
                ctypes.c_int,
            ),
            (
                "simulate",
                [
                    *graph,
                    ctypes.c_int,
                    ctypes.c_double,
                    ctypes.c_long,
                    ctypes.c_long,
                    dp,
                    dp,
                    dp,
                    ctypes.c_void_p,
                    lp,
                    lp,
                ],
                ctypes.c_int,
            ),
        ):
            fn = getattr(lib, f"{pre}_{name}")
            fn.argtypes, fn.restype = args, res
            self._fn[name] = fn
        g = net.graph
        self._head = np.ascontiguousarray(g.head, dtype=np.intc)
        self._tail = np.ascontiguousarray(g.tail, dtype=np.intc)
        self._ntype = np.ascontiguousarray(net.node_type, dtype=np.intc)
        self._etype = np.ascontiguousarray(net.edge_type, dtype=np.intc)
        if int(self._fn["n_states"](g.n_nodes, g.n_edges, *self._types())) != net.n:
            raise ExportError(
                f"{library}: its C has other element types than the network {net.name!r} (stale build?)"
            )
        self._work = ctypes.create_string_buffer(int(self._fn["work_size"](g.n_nodes, g.n_edges)))
        self._lib = lib

    def _types(self):
        ip = ctypes.POINTER(ctypes.c_int)
        return (self._ntype.ctypes.data_as(ip), self._etype.ctypes.data_as(ip))

    def _g(self):
        ip = ctypes.POINTER(ctypes.c_int)
        g = self.network.graph
        return (
            g.n_nodes,
            g.n_edges,
            self._head.ctypes.data_as(ip),
            self._tail.ctypes.data_as(ip),
            *self._types(),
        )

    @staticmethod
    def _p(a: np.ndarray):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def _x(self, x) -> np.ndarray:
        a = np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1))
        if a.size != self.network.n:
            raise ExportError(f"x: expected {self.network.n} values, found {a.size}")
        return a

    def _pv(self, p) -> np.ndarray:
        v = np.ascontiguousarray(self.network.param_vector(p), dtype=float)
        return v if v.size else np.zeros(1)

    def rhs(self, x, p) -> np.ndarray:
        """The network vector field, evaluated by the compiled kernels."""
        xv, pv, out = self._x(x), self._pv(p), np.zeros(self.network.n)
        st = self._fn["rhs"](*self._g(), self._p(xv), self._p(pv), self._p(out), self._work)
        if st:
            raise ExportError(f"rhs: {_NET_STATUS.get(st, st)}")
        return out

    def hamiltonian(self, x, p) -> float:
        return float(
            self._fn["hamiltonian"](*self._g(), self._p(self._x(x)), self._p(self._pv(p)), self._work)
        )

    @cached_property
    def jacobian_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of the Jacobian's block entries (duplicates are summed)."""
        nnz = int(self._fn["jac_nnz"](*self._g()))
        r, c = np.zeros(nnz, dtype=np.int_), np.zeros(nnz, dtype=np.int_)
        lp = ctypes.POINTER(ctypes.c_long)
        st = self._fn["jac_pattern"](*self._g(), r.ctypes.data_as(lp), c.ctypes.data_as(lp), self._work)
        if st:
            raise ExportError(f"jacobian pattern: {_NET_STATUS.get(st, st)}")
        return r, c

    def jacobian(self, x, p):
        """The sparse Jacobian df/dx (scipy CSR), assembled from per-node/per-edge blocks."""
        from scipy.sparse import coo_matrix

        r, c = self.jacobian_pattern
        vals = np.zeros(r.size)
        st = self._fn["jac_values"](
            *self._g(), self._p(self._x(x)), self._p(self._pv(p)), self._p(vals), self._work
        )
        if st:
            raise ExportError(f"jacobian: {_NET_STATUS.get(st, st)}")
        n = self.network.n
        return coo_matrix((vals, (r, c)), shape=(n, n)).tocsr()

    def simulate(self, method: str, dt: float, nsteps: int, stride: int, x0, p):
        """``nsteps`` fixed steps of ``method``: ``"rk4"``; ``"implicit"`` (SDIRK3, Newton with
        the block lower-triangular Jacobian); ``"rosenbrock"`` (ROS34PW2 with that W).
        Returns (states every ``stride`` steps, status, steps done, Newton iterations)."""
        if method not in _NET_METHODS:
            raise ExportError(f"method {method!r}: expected one of {sorted(_NET_METHODS)}")
        check_steps(dt, nsteps, stride)
        x = self._x(x0).copy()
        pv = self._pv(p)
        traj = np.zeros((nsteps // stride + 1, self.network.n))
        done, iters = ctypes.c_long(0), ctypes.c_long(0)
        st = self._fn["simulate"](
            *self._g(),
            _NET_METHODS[method],
            float(dt),
            int(nsteps),
            int(stride),
            self._p(x),
            self._p(pv),
            self._p(traj),
            self._work,
            ctypes.byref(done),
            ctypes.byref(iters),
        )
        return traj, int(st), int(done.value), int(iters.value)

    def integrate_adaptive(self, t, x0, p, rtol: float = 1e-6, atol: float = 1e-9):
        """Adaptive ROS34PW2 (Rosenbrock-W, order 3 with an order-2 error estimate, L-stable;
        W = the block-diagonal Jacobian) through the times ``t``. Returns (states at ``t``,
        status, stats dict: steps, rejected, rhs, jacobians)."""
        tt = np.asarray(t, dtype=float).reshape(-1)
        if tt.size < 1 or np.any(np.diff(tt) <= 0) or not np.all(np.isfinite(tt)):
            raise ExportError("t: expected finite, strictly increasing times")
        x = self._x(x0).copy()
        pv = self._pv(p)
        traj = np.zeros((tt.size, self.network.n))
        traj[0] = x
        h = ctypes.c_double(0.0)
        stats = np.zeros(4, dtype=np.int_)
        lp = ctypes.POINTER(ctypes.c_long)
        st = 0
        for k in range(1, tt.size):
            st = self._fn["integrate_adaptive"](
                *self._g(),
                tt[k - 1],
                tt[k],
                float(rtol),
                float(atol),
                self._p(x),
                self._p(pv),
                ctypes.byref(h),
                self._work,
                stats.ctypes.data_as(lp),
            )
            if st:
                traj = traj[:k]
                break
            traj[k] = x
        names = ("steps", "rejected", "rhs", "jacobians")
        return traj, int(st), {n: int(v) for n, v in zip(names, stats, strict=True)}

    @staticmethod
    def status_message(code: int) -> str:
        return _NET_STATUS.get(code, f"status {code}")


@lru_cache(maxsize=32)
def _built(template: NetworkTemplate, cache_dir, flags, compiler) -> tuple[GeneratedNetworkC, Path]:
    """Generate (into a temporary directory) and compile once per template and options; the
    library itself lives in the content-addressed build cache."""
    tmp = tempfile.mkdtemp(prefix="phsym-net-")
    try:
        gen = generate_network_c(template, tmp)
        lib = compile_c(
            gen.sources,
            gen.prefix,
            flags=STRICT_FLAGS if flags is None else flags,
            compiler=compiler,
            cache_dir=cache_dir,
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return gen, lib


def load_network(
    net: Network,
    *,
    directory: str | Path | None = None,
    cache_dir: Path | None = None,
    flags: Sequence[str] | None = None,
    compiler: str | None = None,
) -> CNetwork:
    """Generate the template's C, compile it (or reuse an identical cached build) and bind it
    to ``net.graph``. The build depends on the template only: every N shares it, and within a
    process a template is generated once (sweeps reuse it for every case)."""
    if directory is None:
        key = (net.template, cache_dir, None if flags is None else tuple(flags), compiler)
        gen, lib = _built(*key)
        if not is_verified(lib):  # the build cache was cleared or damaged meanwhile: build again
            _built.cache_clear()
            gen, lib = _built(*key)
        return CNetwork(gen, lib, net)
    gen = generate_network_c(net.template, directory)
    lib = compile_c(
        gen.sources,
        gen.prefix,
        flags=STRICT_FLAGS if flags is None else tuple(flags),
        compiler=compiler,
        cache_dir=cache_dir,
    )
    return CNetwork(gen, lib, net)
