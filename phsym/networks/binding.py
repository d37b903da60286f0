"""The compiled C of a templated network bound to its graph and element types (ctypes):
:class:`CNetwork`, :func:`load_network`.

Besides the fixed-step and block-triangular Rosenbrock integrators, :class:`CNetwork` binds the
exact structured Newton solve: a block LU of ``I - c J`` on the graph's pattern, whose vertices
are the nodes and edges with their element types' state counts and offsets
(:meth:`CNetwork.vertex_layout`), its minimum-degree order and fill computed once per graph and
element types (:mod:`phsym._blockplan`), with an adaptive ROS34PW2 and a variable-order BDF on
it (:meth:`CNetwork.integrate_exact`, :meth:`CNetwork.integrate_bdf`).

The builds are kept in bounded LRU maps keyed on content (:attr:`NetworkTemplate.content_key`,
the graph and the element types), never on object identity: the generated library per
template, the elimination plan per graph and element types.
"""

from __future__ import annotations

import ctypes
import functools
import shutil
import tempfile
import threading
from collections.abc import Mapping, Sequence
from functools import cached_property
from pathlib import Path

import numpy as np

from .._blockplan import CLONG, BlockPlan, block_plan
from .._memo import ContentLRU
from ..build import SIMULATION_FLAGS, compile_c, is_verified
from ..casadi_export import ExportError
from ..codegen import check_steps
from .c_code import _NET_STATUS, GeneratedNetworkC, generate_network_c
from .discrete_gradient import ph_structure_key
from .elements import NetworkTemplate
from .network import Network

__all__ = ["CNetwork", "load_network"]


_NET_METHODS = {"rk4": 0, "implicit": 1, "rosenbrock": 2}

_PLAN_FIELDS = ("order", "dim", "soff", "doff", "nptr", "npos", "loff", "uoff", "uptr", "ua", "ub", "ut")


class _CPlan(ctypes.Structure):
    """The C ``<pre>_block_plan`` (field order as in ``network.h.in``)."""

    _fields_ = [
        ("nv", ctypes.c_long),
        *[(f, ctypes.POINTER(ctypes.c_long)) for f in _PLAN_FIELDS],
        ("nvals", ctypes.c_long),
        ("nnz", ctypes.c_long),
        ("dest", ctypes.POINTER(ctypes.c_long)),
        ("nfac", ctypes.c_long),
        ("p1", ctypes.c_long),
        ("p2", ctypes.c_long),
        ("nside", ctypes.c_long),
        ("ndq", ctypes.c_long),
        ("dq", ctypes.POINTER(ctypes.c_long)),
        ("dk", ctypes.POINTER(ctypes.c_long)),
    ]


_PLANS = ContentLRU(8)
"""Elimination plans by (template digest, graph, element types, update budget): the symbolic
factorisation is done once per graph and types (its arrays are read-only, shared by every
binding)."""

MAX_EXACT_UPDATES = 20_000_000
"""Schur updates of one exact factorisation beyond which the plan is an incomplete block LU (a
2-D grid of 10,000 nodes takes 8.3 million, 14 million in minimum degree's order; a ring of
100,000 0.8 million; a random 3-regular graph of 10,000 would take billions, and the plan alone
filled 20 GB of memory before this limit)."""


def _times(t) -> np.ndarray:
    """Output times as the adaptive C integrators take them (finite, strictly increasing)."""
    tt = np.ascontiguousarray(np.asarray(t, dtype=float).reshape(-1))
    if tt.size < 1 or np.any(np.diff(tt) <= 0) or not np.all(np.isfinite(tt)):
        raise ExportError("t: expected finite, strictly increasing times")
    return tt


def _reached(traj: np.ndarray, st: int) -> np.ndarray:
    """``traj`` (NaN-filled rows of the output times) cut after the last row reached on failure."""
    if not st:
        return traj
    reached = np.flatnonzero(np.all(np.isfinite(traj), axis=1))
    return traj[: (reached[-1] + 1 if reached.size else 1)]


@functools.lru_cache(maxsize=64)
def _bind(library: str, pre: str) -> tuple[ctypes.CDLL, dict]:
    """The library's functions with their C signatures, set up once per library file (a
    build's path names its content; every binding of it shares them)."""
    lib = ctypes.CDLL(library)
    dp, lp, ip = (
        ctypes.POINTER(ctypes.c_double),
        ctypes.POINTER(ctypes.c_long),
        ctypes.POINTER(ctypes.c_int),
    )
    graph = [ctypes.c_long, ctypes.c_long, ip, ip, ip, ip]  # N, M, head, tail, node/edge types
    fns: dict = {}
    for name, args, res in (
        ("work_size", [ctypes.c_long, ctypes.c_long], ctypes.c_ulong),
        ("n_states", [ctypes.c_long, ctypes.c_long, ip, ip], ctypes.c_long),
        ("rhs", [*graph, dp, dp, dp, ctypes.c_void_p], ctypes.c_int),
        ("hamiltonian", [*graph, dp, dp, ctypes.c_void_p], ctypes.c_double),
        ("energy", [*graph, ctypes.c_long, dp, dp, ctypes.c_void_p, dp, dp, dp], ctypes.c_int),
        ("jac_nnz", graph, ctypes.c_long),
        ("jac_pattern", [*graph, lp, lp, ctypes.c_void_p], ctypes.c_int),
        ("jac_values", [*graph, dp, dp, dp, ctypes.c_void_p], ctypes.c_int),
        ("plan_check", [*graph, ctypes.c_void_p, ctypes.c_void_p, ip], ctypes.c_int),
        ("block_factor", [ctypes.c_void_p, dp, ctypes.c_double, dp, ip], ctypes.c_int),
        ("block_solve", [ctypes.c_void_p, dp, ip, dp], None),
        (
            "integrate_exact",
            [
                *graph,
                ctypes.c_void_p,
                dp,
                ctypes.c_long,
                ctypes.c_double,
                ctypes.c_double,
                ctypes.c_long,
                dp,
                dp,
                dp,
                dp,
                ctypes.c_void_p,
                dp,
                dp,
                ip,
                lp,
            ],
            ctypes.c_int,
        ),
        (
            "integrate_bdf",
            [
                *graph,
                ctypes.c_void_p,
                dp,
                ctypes.c_long,
                ctypes.c_double,
                ctypes.c_double,
                dp,
                dp,
                dp,
                ctypes.c_void_p,
                dp,
                dp,
                dp,
                ip,
                lp,
                ctypes.c_int,
                ctypes.c_int,
            ],
            ctypes.c_int,
        ),
        ("bdf_size", [ctypes.c_long, ctypes.c_long, ctypes.c_long], ctypes.c_long),
        (
            "integrate_adaptive",
            [
                *graph,
                dp,
                ctypes.c_long,
                ctypes.c_double,
                ctypes.c_double,
                dp,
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
        fns[name] = fn
    return lib, fns


class CNetwork:
    """The compiled C of a :class:`NetworkTemplate` bound to a :class:`Graph` and the element
    types of a :class:`Network` (ctypes)."""

    def __init__(self, gen: GeneratedNetworkC, library: Path, net: Network) -> None:
        self.gen, self.library, self.network = gen, library, net
        lib, fns = _bind(str(library), gen.prefix)
        self._fn = dict(fns)
        g = net.graph
        # what the library is bound to, fixed here: the sizes of every buffer handed to the C
        # follow the library and this graph, not the network object (changed later behind its
        # frozen dataclass's back, it would size them for other content)
        self._N, self._M = g.n_nodes, g.n_edges
        self._head = np.ascontiguousarray(g.head, dtype=np.intc)
        self._tail = np.ascontiguousarray(g.tail, dtype=np.intc)
        self._ntype = np.ascontiguousarray(net.node_type, dtype=np.intc)
        self._etype = np.ascontiguousarray(net.edge_type, dtype=np.intc)
        self._n, self._n_p = net.n, net.n_p
        self._key = (net.template.content_key, g, net.node_type, net.edge_type)
        self._layout = self.layout_of(net)
        if int(self._fn["n_states"](self._N, self._M, *self._types())) != self._n:
            raise ExportError(
                f"{library}: its C has other element types than the network {net.name!r} (stale build?)"
            )
        self._pv_last: tuple[np.ndarray, np.ndarray] | None = None
        self._work = ctypes.create_string_buffer(int(self._fn["work_size"](self._N, self._M)))
        self._lib = lib

    def _types(self):
        ip = ctypes.POINTER(ctypes.c_int)
        return (self._ntype.ctypes.data_as(ip), self._etype.ctypes.data_as(ip))

    def _g(self):
        ip = ctypes.POINTER(ctypes.c_int)
        return (
            self._N,
            self._M,
            self._head.ctypes.data_as(ip),
            self._tail.ctypes.data_as(ip),
            *self._types(),
        )

    @staticmethod
    def _p(a: np.ndarray):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def _x(self, x) -> np.ndarray:
        a = np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1))
        if a.size != self._n:
            raise ExportError(f"x: expected {self._n} values, found {a.size}")
        return a

    def _pv(self, p) -> np.ndarray:
        # the vector last checked, reused for the same values (bit for bit): simulate passes
        # one vector to the integrator and then to energy
        a = None
        if not isinstance(p, Mapping) and p is not None:
            try:
                a = np.asarray(p, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                a = None  # param_vector names what is wrong
            last = self._pv_last
            # the bytes, not ==: -0.0 == 0.0, but the kernels may tell them apart (atan2, 1 / x)
            if a is not None and last is not None and a.tobytes() == last[0].tobytes():
                return last[1]
        v = np.ascontiguousarray(self.network.param_vector(p), dtype=float)
        if v.size != self._n_p:
            raise ExportError(
                f"network {self.network.name!r}: {v.size} parameter values, but its library was bound "
                f"for {self._n_p} (the network changed after load_network: load it again)"
            )
        v = v if v.size else np.zeros(1)
        if a is not None:
            v = v.copy()  # not a view of the caller's array, which may change later
            v.flags.writeable = False
            self._pv_last = (a.copy(), v)
        return v

    def rhs(self, x, p) -> np.ndarray:
        """The network vector field, evaluated by the compiled kernels."""
        xv, pv, out = self._x(x), self._pv(p), np.zeros(self._n)
        st = self._fn["rhs"](*self._g(), self._p(xv), self._p(pv), self._p(out), self._work)
        if st:
            raise ExportError(f"rhs: {_NET_STATUS.get(st, st)}")
        return out

    def hamiltonian(self, x, p) -> float:
        return float(
            self._fn["hamiltonian"](*self._g(), self._p(self._x(x)), self._p(self._pv(p)), self._work)
        )

    def energy(self, X, p) -> tuple[np.ndarray, np.ndarray]:
        """``H`` and ``dH/dt = grad H . f`` at each row of ``X`` (states, one row per time),
        evaluated by the compiled kernels in one call: what :func:`phsym.simulate` reports along
        the trajectory of a C integrator."""
        Xa = np.ascontiguousarray(np.asarray(X, dtype=float))
        if Xa.ndim != 2 or Xa.shape[1] != self._n:
            raise ExportError(f"X: expected rows of {self._n} states, found shape {Xa.shape}")
        K = Xa.shape[0]
        H, dHdt, scratch = np.zeros(max(1, K)), np.zeros(max(1, K)), np.zeros(max(1, self._n))
        st = self._fn["energy"](
            *self._g(),
            K,
            self._p(Xa if Xa.size else np.zeros(1)),
            self._p(self._pv(p)),
            self._work,
            self._p(scratch),
            self._p(H),
            self._p(dHdt),
        )
        if st:
            raise ExportError(f"energy: {_NET_STATUS.get(st, st)}")
        return H[:K], dHdt[:K]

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
        n = self._n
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
        traj = np.zeros((nsteps // stride + 1, self._n))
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
        W = the block-diagonal Jacobian) through the times ``t``, stepping to each of them (no
        dense output: the cubic Hermite interpolant's end slopes f(x) carry the stiff
        components' end-state errors times their rate, and with the W of this method that put
        interpolated states of a stiff damper (c / m = 2e4) 1,000 times outside ``atol + rtol |x|``,
        review 17). Returns (states at ``t``, status, stats dict: steps, rejected, rhs,
        jacobians); on failure the states up to the last output time reached."""
        tt = _times(t)
        x, pv = self._x(x0).copy(), self._pv(p)
        traj = np.full((tt.size, self._n), np.nan)
        h = ctypes.c_double(0.0)
        stats = np.zeros(4, dtype=CLONG)
        st = self._fn["integrate_adaptive"](
            *self._g(),
            self._p(tt),
            tt.size,
            float(rtol),
            float(atol),
            self._p(x),
            self._p(pv),
            self._p(traj),
            ctypes.byref(h),
            self._work,
            stats.ctypes.data_as(ctypes.POINTER(ctypes.c_long)),
        )
        names = ("steps", "rejected", "rhs", "jacobians")
        return _reached(traj, st), int(st), {n: int(v) for n, v in zip(names, stats, strict=True)}

    def vertex_layout(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Block size, state offset and kind (0 edge, 1 node) of every vertex of the block
        graph: the nodes ``0 .. N-1``, then the edges, each of its element type's state count
        at its offset in ``x`` (:attr:`Network.offsets`; a stateless element has size 0 and
        takes no part in the solve).

        Examples
        --------
        Two node types of 2 and 1 states on a line of three, one-state edges:

        >>> import sympy as sp
        >>> from phsym.networks import EdgeKernel, Graph, NetworkTemplate, NodeKernel
        >>> q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
        >>> m, k, c = sp.symbols("m k c", positive=True)
        >>> heavy = NodeKernel((q, p), (a,), [p / m, a], [p / m], hamiltonian=p**2 / (2 * m))
        >>> light = NodeKernel((q,), (a,), [a / c], [q / c], hamiltonian=q**2 / (2 * c))
        >>> edge = EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
        >>> t = NetworkTemplate("mixed_doc", {"heavy": heavy, "light": light}, edge, (m, k, c))
        >>> net = t.on(Graph.line(3), node_type=["heavy", "light", "heavy"])
        >>> dims, offs, kinds = CNetwork.layout_of(net)
        >>> dims.tolist(), offs.tolist(), kinds.tolist()
        ([2, 1, 2, 1, 1], [0, 2, 3, 5, 6], [1, 1, 1, 0, 0])
        """
        return self._layout

    @staticmethod
    def layout_of(net: Network) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`vertex_layout` of ``net`` (without a compiled library)."""
        t, g = net.template, net.graph
        sn = np.array([len(k.states) for k in t.node_kernels], dtype=np.int64)
        se = np.array([len(k.states) for k in t.edge_kernels], dtype=np.int64)
        dims = np.concatenate([sn[list(net.node_type)], se[list(net.edge_type)]]).astype(np.int64)
        on, oe = net.offsets
        offs = np.concatenate([on, oe]).astype(np.int64)
        kinds = np.concatenate([np.ones(g.n_nodes, dtype=np.int64), np.zeros(g.n_edges, dtype=np.int64)])
        return dims, offs, kinds

    @cached_property
    def block_plan(self) -> BlockPlan:
        """The elimination order and fill pattern of the exact Newton solve (once per graph and
        element types)."""

        def make() -> BlockPlan:
            try:
                return block_plan(*self.vertex_layout(), *self.jacobian_pattern, max_updates=budget)
            except ValueError as exc:  # e.g. a block of more than 64 states
                raise ExportError(f"network {self.network.name!r}: {exc}") from exc

        budget = MAX_EXACT_UPDATES  # in the key: a changed budget makes its own plan
        return _PLANS.get_or_make((*self._key, budget), make)

    def _exact_plan(self, what: str) -> BlockPlan:
        """The block plan, refused for ``what`` if it is an incomplete block LU (only the BDF's
        Newton iteration, which tests its own convergence, may use one)."""
        P = self.block_plan
        if not P.exact:
            raise ExportError(
                f"network {self.network.name!r}: {what} needs the exact Newton solve, but this graph "
                f"fills in beyond {MAX_EXACT_UPDATES:,} block Schur updates per factorisation (a graph "
                "without small separators: a random regular graph, a small world); the plan is an "
                "incomplete block LU, which integrator='c_bdf' can use (its Newton iteration converges "
                "more slowly, at the same accuracy; cvodes's sparse LU fills in the same way: 41 s on "
                "a random 3-regular graph of 2,000 nodes where c_bdf takes 1.6 s)"
            )
        return P

    @cached_property
    def _cplan(self) -> _CPlan:
        P = self.block_plan
        ptr = ctypes.POINTER(ctypes.c_long)
        return _CPlan(
            P.dim.size,
            *[getattr(P, f).ctypes.data_as(ptr) for f in _PLAN_FIELDS],
            P.nvals,
            P.dest.size,
            P.dest.ctypes.data_as(ptr),
            P.nfac,
            P.p1,
            P.p2,
            P.nside,
            P.dq.size,
            P.dq.ctypes.data_as(ptr),
            P.dk.ctypes.data_as(ptr),
        )

    def newton_solve(self, x, p, c: float, b) -> np.ndarray:
        """``(I - c df/dx(x)) v = b`` by the exact structured block LU (for tests and checks)."""
        self._exact_plan("newton_solve")
        r, _ = self.jacobian_pattern
        jac, xv, pv = np.zeros(r.size), self._x(x), self._pv(p)
        st = self._fn["jac_values"](*self._g(), self._p(xv), self._p(pv), self._p(jac), self._work)
        if st:
            raise ExportError(f"jacobian: {_NET_STATUS.get(st, st)}")
        lu, piv = np.zeros(max(1, self.block_plan.nvals)), np.zeros(max(1, self._n), dtype=np.intc)
        ip = ctypes.POINTER(ctypes.c_int)
        # block_factor and block_solve trust their plan (the integrators check it at their start)
        if self._fn["plan_check"](*self._g(), ctypes.byref(self._cplan), self._work, piv.ctypes.data_as(ip)):
            raise ExportError(
                f"network {self.network.name!r}: its block plan does not fit this graph and its element "
                "types (changed since block_plan made it?)"
            )
        st = self._fn["block_factor"](
            ctypes.byref(self._cplan), self._p(jac), float(c), self._p(lu), piv.ctypes.data_as(ip)
        )
        if st:
            raise ExportError(f"block_factor: {_NET_STATUS.get(st, st)}")
        v = self._x(b).copy()
        self._fn["block_solve"](ctypes.byref(self._cplan), self._p(lu), piv.ctypes.data_as(ip), self._p(v))
        return v

    def integrate_exact(
        self, t, x0, p, rtol: float = 1e-6, atol: float = 1e-9, jac_reuse: int = 1, fixed: bool = False
    ):
        """Adaptive ROS34PW2 with the exact Jacobian and the structured block LU through the
        times ``t``; the Jacobian is kept for ``jac_reuse`` accepted steps and the factors
        while the step is unchanged; it steps to each output time (as :meth:`integrate_adaptive`:
        the cubic Hermite interpolant between steps amplified the stiff rows' end-state errors by
        h times their rate, 300 times ``atol + rtol |x|`` on a nonlinear chain with c / m = 2e3 where
        stepping gave 1.6, review 17). ``fixed=True``: no error control, one step
        per interval of the uniform grid ``t`` (for order tests). Returns (states at ``t``,
        status, stats dict: steps, rejected, rhs, jacobians, factorisations); on failure the
        states up to the last output time reached."""
        tt = _times(t)
        h0 = 0.0
        if fixed:
            if tt.size > 1 and not np.allclose(np.diff(tt), tt[1] - tt[0], rtol=1e-12, atol=0.0):
                raise ExportError("t: fixed=True needs a uniform grid")
            rtol = atol = 1e300  # every step is accepted, and its size is the grid's
            h0 = float(tt[1] - tt[0]) if tt.size > 1 else 0.0
        if not isinstance(jac_reuse, (int, np.integer)) or isinstance(jac_reuse, bool) or jac_reuse < 1:
            raise ExportError(f"jac_reuse: expected a positive integer, found {jac_reuse!r}")
        x, pv = self._x(x0).copy(), self._pv(p)
        P = self._exact_plan("the Rosenbrock method with the exact Jacobian (c_rosenbrock_exact)")
        jac, lu = np.zeros(max(1, P.dest.size)), np.zeros(max(1, P.nvals))
        piv = np.zeros(max(1, self._n), dtype=np.intc)
        traj = np.full((tt.size, self._n), np.nan)
        h = ctypes.c_double(h0)
        stats = np.zeros(5, dtype=CLONG)
        st = self._fn["integrate_exact"](
            *self._g(),
            ctypes.byref(self._cplan),
            self._p(tt),
            tt.size,
            float(rtol),
            float(atol),
            int(jac_reuse),
            self._p(x),
            self._p(pv),
            self._p(traj),
            ctypes.byref(h),
            self._work,
            self._p(jac),
            self._p(lu),
            piv.ctypes.data_as(ctypes.POINTER(ctypes.c_int)),
            stats.ctypes.data_as(ctypes.POINTER(ctypes.c_long)),
        )
        names = ("steps", "rejected", "rhs", "jacobians", "factorisations")
        return _reached(traj, st), int(st), {n: int(v) for n, v in zip(names, stats, strict=True)}

    def integrate_bdf(
        self,
        t,
        x0,
        p,
        rtol: float = 1e-6,
        atol: float = 1e-9,
        threads: int = 1,
        factors: str = "double",
    ):
        """Variable-order (1-5), variable-step BDF with the exact Jacobian and the structured
        block LU, through the times ``t``, on ``threads`` threads (1 or 2; the results are the
        same to the bit), with the factors kept in ``factors`` precision: "double", or "single"
        (computed in double, rounded to float, the solve summed in double; see
        :class:`phsym.CBDF`).
        Returns (states at ``t``, status, stats dict: steps, rejected, rhs, jacobians,
        factorisations, newton_failures, fallbacks_to_double); on failure the states up to the
        last output time reached."""
        if isinstance(threads, bool) or not isinstance(threads, int) or threads not in (1, 2):
            raise ValueError(f"integrate_bdf: threads must be 1 or 2, found {threads!r}")
        if not isinstance(factors, str) or factors not in FACTORS:
            raise ValueError(f"integrate_bdf: factors must be one of {FACTORS}, found {factors!r}")
        tt = _times(t)
        x, pv = self._x(x0).copy(), self._pv(p)
        P, n = self.block_plan, self._n
        jac, lu = np.zeros(max(1, P.dest.size)), np.zeros(max(1, P.nvals))
        size = self._fn["bdf_size"](self._N, self._M, n)
        piv, bdf = np.zeros(max(1, n), dtype=np.intc), np.zeros(max(1, size))
        traj = np.full((tt.size, n), np.nan)
        stats = np.zeros(7, dtype=CLONG)
        lp, ip = ctypes.POINTER(ctypes.c_long), ctypes.POINTER(ctypes.c_int)
        st = self._fn["integrate_bdf"](
            *self._g(),
            ctypes.byref(self._cplan),
            self._p(tt),
            tt.size,
            float(rtol),
            float(atol),
            self._p(x),
            self._p(pv),
            self._p(traj),
            self._work,
            self._p(bdf),
            self._p(jac),
            self._p(lu),
            piv.ctypes.data_as(ip),
            stats.ctypes.data_as(lp),
            threads,
            int(factors == "single"),
        )
        names = (
            "steps",
            "rejected",
            "rhs",
            "jacobians",
            "factorisations",
            "newton_failures",
            "fallbacks_to_double",
        )
        return _reached(traj, st), int(st), {n: int(v) for n, v in zip(names, stats, strict=True)}

    @property
    def has_discrete_gradient(self) -> bool:
        """Whether the library has the discrete gradient (a template of pH element types)."""
        return hasattr(self._lib, f"{self.gen.prefix}_simulate_dg")

    def simulate_dg(
        self, dt: float, nsteps: int, stride: int, x0, p, newton_tol: float = 1e-12, newton_maxit: int = 20
    ):
        """``nsteps`` fixed Gonzalez discrete-gradient steps (order 2; the network vector field
        in effort form with every element's discrete gradient, so that ``H(x') - H(x) =
        -dt sum e^T R e`` to round-off and the Newton residual; see ``network_dg.c.in``),
        simplified Newton by the structured block LU on ``I - dt/2 df/dx``. A step is accepted
        only when the Newton correction ``|dx|_inf <= newton_tol (1 + |x'|_inf)`` within
        ``newton_maxit`` iterations (the matrix refreshed once at the midpoint).

        Returns (states every ``stride`` steps, energy log (steps done x 4: H before, H after,
        dt * dissipation, dt * supply = 0), status, steps done, stats dict: newton_iterations,
        jacobians, factorisations).

        Raises
        ------
        ExportError
            The template is not one of pH element types (its C has no discrete gradient).
        """
        pre = self.gen.prefix
        if not self.has_discrete_gradient:
            raise ExportError(
                f"network {self.network.name!r}: its template {self.network.template.name!r} has no "
                "discrete gradient (its kernels are not pH element types of phsym.network or "
                "phsym.ph_template)"
            )
        check_steps(dt, nsteps, stride)
        if not (newton_tol > 0 and np.isfinite(newton_tol)):
            raise ExportError(f"newton_tol: expected a finite positive number, found {newton_tol!r}")
        if (
            not isinstance(newton_maxit, (int, np.integer))
            or isinstance(newton_maxit, bool)
            or newton_maxit < 1
        ):
            raise ExportError(f"newton_maxit: expected a positive integer, found {newton_maxit!r}")
        fn = self._fn.get("simulate_dg")
        if fn is None:
            dp, lp, ip = (
                ctypes.POINTER(ctypes.c_double),
                ctypes.POINTER(ctypes.c_long),
                ctypes.POINTER(ctypes.c_int),
            )
            fn = getattr(self._lib, f"{pre}_simulate_dg")
            fn.argtypes = [
                ctypes.c_long,
                ctypes.c_long,
                ip,
                ip,
                ip,
                ip,
                ctypes.c_void_p,
                ctypes.c_double,
                ctypes.c_long,
                ctypes.c_long,
                ctypes.c_double,
                ctypes.c_long,
                dp,
                dp,
                dp,
                dp,
                ctypes.c_void_p,
                dp,
                dp,
                ip,
                lp,
                lp,
            ]
            fn.restype = ctypes.c_int
            self._fn["simulate_dg"] = fn
        n = self._n
        x, pv = self._x(x0).copy(), self._pv(p)
        P = self._exact_plan("the discrete gradient's Newton solve")
        jac, lu = np.zeros(max(1, P.dest.size)), np.zeros(max(1, P.nvals))
        piv = np.zeros(max(1, n), dtype=np.intc)
        traj = np.zeros((nsteps // stride + 1, n))
        energy = np.zeros((max(1, nsteps), 4))
        done = ctypes.c_long(0)
        stats = np.zeros(3, dtype=CLONG)
        lp, ip = ctypes.POINTER(ctypes.c_long), ctypes.POINTER(ctypes.c_int)
        st = fn(
            *self._g(),
            ctypes.byref(self._cplan),
            float(dt),
            int(nsteps),
            int(stride),
            float(newton_tol),
            int(newton_maxit),
            self._p(x),
            self._p(pv),
            self._p(traj),
            self._p(energy),
            self._work,
            self._p(jac),
            self._p(lu),
            piv.ctypes.data_as(ip),
            ctypes.byref(done),
            stats.ctypes.data_as(lp),
        )
        names = ("newton_iterations", "jacobians", "factorisations")
        info = {k: int(v) for k, v in zip(names, stats, strict=True)}
        return traj, energy[: done.value], int(st), int(done.value), info

    @staticmethod
    def status_message(code: int, adaptive: bool = False) -> str:
        """The message of a status code of the network C; ``adaptive``: of an adaptive method
        (c_rosenbrock, c_bdf), whose status 1 is a step size that fell below its minimum or a
        step rejected again and again, not a Newton failure at a fixed ``dt``."""
        if adaptive and code == 1:
            return (
                "the step size fell below its minimum or a step was rejected 50-100 times in a row "
                "(the solution may blow up or stop being smooth there; check the model and x0)"
            )
        return _NET_STATUS.get(code, f"status {code}")


_BINDINGS = ContentLRU(8)
"""Bindings (:class:`CNetwork`) by library, network content and thread (:func:`_shared_binding`)."""

FACTORS = ("double", "single")
"""The precisions of :meth:`CNetwork.integrate_bdf`'s factors (``factors``)."""

NETWORK_FLAGS: tuple[str, ...] = (*SIMULATION_FLAGS, "-pthread", "-DPHSYM_THREADS")
"""The network library's default flags: the simulation flags, with POSIX threads for
``integrate_bdf``'s second thread."""

_BUILDS = ContentLRU(32)
"""Generated and compiled network C by (template content, the pH structure of its types for the
discrete gradient, cache directory, flags, compiler);
the library itself lives in the content-addressed build cache (:mod:`phsym.build`)."""


def _build(template: NetworkTemplate, cache_dir, flags, compiler) -> tuple[GeneratedNetworkC, Path]:
    """Generate (into a temporary directory) and compile ``template``."""
    tmp = tempfile.mkdtemp(prefix="phsym-net-")
    try:
        gen = generate_network_c(template, tmp)
        lib = compile_c(
            gen.sources,
            gen.prefix,
            flags=NETWORK_FLAGS if flags is None else flags,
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
        gen, lib = _cached_build(net.template, (cache_dir, None if flags is None else tuple(flags), compiler))
        return CNetwork(gen, lib, net)
    gen = generate_network_c(net.template, directory)
    lib = compile_c(
        gen.sources,
        gen.prefix,
        flags=NETWORK_FLAGS if flags is None else tuple(flags),
        compiler=compiler,
        cache_dir=cache_dir,
    )
    return CNetwork(gen, lib, net)


def _cached_build(template: NetworkTemplate, opts: tuple) -> tuple[GeneratedNetworkC, Path]:
    """The template's generated C and library for ``opts`` (cache directory, flags,
    compiler), generated and compiled once per process and checked against the build
    cache's manifest at every call."""
    key = (template.content_key, ph_structure_key(template), *opts)
    gen, lib = _BUILDS.get_or_make(key, lambda: _build(template, *opts))
    if not is_verified(lib):  # the build cache was cleared or damaged meanwhile: build again
        _BUILDS.discard(key)
        gen, lib = _BUILDS.get_or_make(key, lambda: _build(template, *opts))
    return gen, lib


_SHARED_MAX_STATES = 20_000
"""Bindings of networks with more states are not kept (:func:`_shared_binding`): their
scratch memory is large, and the set-up it saves is small beside their integration."""


def _shared_binding(net: Network, cache_dir: Path | None = None) -> CNetwork:
    """:func:`load_network` for :func:`phsym.simulate`'s strategies: one binding per library,
    network content and thread, kept between calls (no ctypes set-up and no parameter check
    again for the same vector). Never handed to a user, who gets a binding of their own from
    :func:`load_network`; never shared between threads (the C runs without the GIL and
    writes its scratch memory). Networks of more than :data:`_SHARED_MAX_STATES` states get a
    binding per call."""
    gen, lib = _cached_build(net.template, (cache_dir, None, None))
    if net.n > _SHARED_MAX_STATES:
        return CNetwork(gen, lib, net)
    bkey = (
        str(lib),
        net.template.content_key,
        net.graph,
        net.node_type,
        net.edge_type,
        threading.get_ident(),
    )
    return _BINDINGS.get_or_make(bkey, lambda: CNetwork(gen, lib, net))
