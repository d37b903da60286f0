"""Generation of standalone C99 for a pH system: CasADi-generated kernels (vector field, its
Jacobian, H, grad H, J - R, g) plus fixed-step integrators from templates shipped with phsym
(RK4, L-stable SDIRK3, Gonzalez discrete gradient) and an example ``main`` printing CSV."""

from __future__ import annotations

import ctypes
import math
import re
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from string import Template
from typing import Any

import casadi as ca
import numpy as np

from . import _sym
from .build import compile_c
from .casadi_export import ExportError, c_prefix, check_assumptions, param_vector, to_casadi
from .cnames import c_comment, c_string
from .system import PHSystem
from .vector_field import VectorField

__all__ = ["MAX_STEPS", "METHODS", "CIntegrator", "GeneratedC", "check_steps", "generate_c", "load"]

METHODS = {"rk4": 0, "implicit": 1, "discrete_gradient": 2}
_STATUS = {
    1: "Newton did not converge (increase newton_maxit or reduce dt)",
    2: "a state became NaN or infinite (reduce dt or use the implicit method)",
    3: "the Newton matrix is singular",
    4: "bad argument (dt <= 0, non-finite state, or unknown method)",
}
# a prefix of lines for CasADi's output only: its kernels have unused parameters
_CASADI_PRAGMA = (
    "/* phsym: CasADi's kernels leave some parameters unused; this file only */\n"
    '#if defined(__GNUC__)\n#pragma GCC diagnostic ignored "-Wunused-parameter"\n#endif\n'
)


@dataclass(frozen=True)
class GeneratedC:
    """Files written by :func:`generate_c`."""

    directory: Path
    prefix: str
    nx: int
    nu: int
    np: int
    header: Path
    sources: tuple[Path, ...]
    main: Path

    @property
    def files(self) -> tuple[Path, ...]:
        return (self.header, *self.sources, self.main, self.directory / f"{self.prefix}_kernels.h")


_STATUS_NAMES = {1: "NEWTON_FAILED", 2: "NONFINITE", 3: "SINGULAR", 4: "BAD_ARGUMENT"}


def _comment_rows(rows: Sequence[tuple[str, str]], indent: str = " *   ") -> str:
    """Lines of a C block comment, ``<label>  <text>`` each (the text through c_comment), for
    the headers' layout of states, inputs, parameters and status codes."""
    if not rows:
        return f"{indent}(none)"
    width = max(len(label) for label, _ in rows)
    return "\n".join(f"{indent}{label:<{width}}  {c_comment(text)}".rstrip() for label, text in rows)


def _status_rows(pre: str, messages: Mapping[int, str]) -> str:
    rows = [(f"{pre.upper()}_OK (0)", "success")]
    rows += [(f"{pre.upper()}_{_STATUS_NAMES[k]} ({k})", messages[k]) for k in sorted(messages)]
    return _comment_rows(rows)


def _fmt(values: Sequence[float]) -> str:
    return ", ".join(repr(float(v)) for v in values) if len(values) else "0.0"


def _csv_field(text: str) -> str:
    """``text`` as one CSV field (RFC 4180: quoted when it holds a comma, quote or line break)."""
    return '"' + text.replace('"', '""') + '"' if any(c in text for c in ',"\r\n') else text


# the largest step count a generated main or a ctypes call accepts: far beyond any feasible
# run and far below a 64-bit LONG_MAX (a 32-bit long lowers the limit to its LONG_MAX)
MAX_STEPS = 10**12
_LONG_MAX = 2 ** (8 * ctypes.sizeof(ctypes.c_long) - 1) - 1


def check_steps(dt: float, nsteps: int, stride: int = 1) -> None:
    """Refuse a step size or step count that C cannot take: ``dt`` must be finite and positive,
    ``nsteps`` in ``0..min(MAX_STEPS, LONG_MAX)`` and ``stride`` in ``1..LONG_MAX`` (a larger
    Python int would wrap silently in a ctypes ``long``).

    Raises
    ------
    ExportError
        Naming ``dt`` and the step count it gives.
    """
    dtf = float(dt)
    if not (math.isfinite(dtf) and dtf > 0):
        raise ExportError(f"dt = {dt!r}: the step size must be finite and positive")
    limit = min(MAX_STEPS, _LONG_MAX)
    if not 0 <= int(nsteps) <= limit:
        raise ExportError(
            f"dt = {dtf!r} gives {int(nsteps)} steps, outside 0..{limit}: use a larger dt or a shorter run"
        )
    if not 1 <= int(stride) <= _LONG_MAX:
        raise ExportError(
            f"dt = {dtf!r} gives {int(stride)} steps per output, outside 1..{_LONG_MAX}: use a larger dt"
        )


def _values(
    label: str, vals: Mapping | Sequence[float] | np.ndarray | None, names: Sequence[str]
) -> list[float]:
    """``vals`` (None: zeros; a mapping name or symbol -> value; or a sequence) as ``len(names)``
    finite floats, or an :class:`ExportError` naming ``label`` and what is wrong."""
    n = len(names)
    if vals is None:
        return [0.0] * n
    if isinstance(vals, Mapping):
        byname = {getattr(k, "name", k): v for k, v in vals.items()}
        unknown = sorted(str(k) for k in set(byname) - set(names))
        missing = [s for s in names if s not in byname]
        if unknown or missing:
            raise ExportError(f"{label}: unknown {unknown}, missing {missing} (expected {list(names)})")
        raw: list[Any] = [byname[s] for s in names]
    else:
        raw = list(np.asarray(vals, dtype=object).reshape(-1)) if not isinstance(vals, str) else [vals]
    try:
        out = [float(v) for v in raw]
    except (TypeError, ValueError):
        raise ExportError(f"{label}: expected numbers ({', '.join(names)}), found {vals!r}") from None
    if not isinstance(vals, Mapping):
        if len(out) != n:
            raise ExportError(f"{label}: expected {n} values ({', '.join(names)}), found {len(out)}")
    bad = [s for s, v in zip(names, out, strict=True) if not math.isfinite(v)]
    if bad:
        raise ExportError(f"{label}: values of {bad} are not finite")
    return out


def generate_c(
    system: PHSystem | VectorField,
    directory: str | Path,
    *,
    prefix: str | None = None,
    x0: Sequence[float] | None = None,
    params: Mapping | Sequence[float] | None = None,
    inputs: Sequence[float] | None = None,
    method: str = "implicit",
    dt: float = 1e-3,
    t_final: float = 1.0,
    every: int = 1,
) -> GeneratedC:
    """Write C99 source and header for ``system`` into ``directory`` (created or replaced
    file by file; other files there are left alone).

    ``x0``, ``params``, ``inputs``, ``method``, ``dt``, ``t_final`` and ``every`` are the
    defaults of the example ``main``; the library itself takes them at run time. The output
    is a pure function of the system and these arguments (byte-for-byte reproducible with
    the same CasADi version).

    Examples
    --------
    >>> import tempfile
    >>> from phsym.models.components import mass_spring_damper
    >>> gen = generate_c(mass_spring_damper(), tempfile.mkdtemp(), params=[1, 1, 0.1], x0=[1, 0])
    >>> sorted(p.name for p in gen.files)
    ['mass_spring_damper.c', 'mass_spring_damper.h', 'mass_spring_damper_kernels.c', \
'mass_spring_damper_kernels.h', 'mass_spring_damper_main.c']
    """
    if method not in METHODS:
        raise ExportError(f"method {method!r}: expected one of {sorted(METHODS)}")
    dt, t_final, every = _main_defaults(dt, t_final, every)
    pre = c_prefix(system.name, prefix)
    model = to_casadi(system, prefix=pre)
    nx, nu, npar = system.n, len(system.inputs), len(system.params)
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", nu)
    p = ca.SX.sym("p", npar)
    kernels = [
        ca.Function(f"{pre}_f", [x, u, p], [model.f(x, u, p)]),
        ca.Function(f"{pre}_jac_f", [x, u, p], [ca.densify(model.jac_f(x, u, p))]),
        ca.Function(f"{pre}_H", [x, p], [model.H(x, p)]),
        ca.Function(f"{pre}_grad_H", [x, p], [ca.densify(model.grad_H(x, p))]),
    ]
    if model.is_ph and model.JR is not None and model.g is not None:
        kernels += [
            ca.Function(f"{pre}_JR", [x, p], [ca.densify(model.JR(x, p))]),
            ca.Function(f"{pre}_g", [x, p], [ca.densify(model.g(x, p))]),
        ]
    elif method == "discrete_gradient":
        raise ExportError(
            f"method 'discrete_gradient' needs a pH system (J - R, g); {system.name!r} is not one"
        )
    x0v = _values("x0", x0, [s.name for s in system.states])
    u0 = _values("inputs", inputs, [u.name for u in system.inputs])
    # the example main's defaults lie in the declared domains (its run-time check would refuse
    # them): x0 here, the given params in param_vector, the placeholder 1.0 here
    check_assumptions(system.states, x0v, label="x0")
    if params is None and npar:
        bad = [s.name for s in system.params if _sym.domain_violation(s, 1.0) is not None]
        if bad:
            raise ExportError(
                f"params: the default value 1.0 of the example main violates the assumptions of {bad}; "
                "give params"
            )
    p0 = param_vector(system, params) if params is not None or npar == 0 else [1.0] * npar
    subs = {
        "pre": pre,
        "PRE": pre.upper(),
        "name": c_comment(system.name),
        "version": c_comment(_version()),
        "nx": nx,
        "nu": nu,
        "np": npar,
        "has_ph": int(model.is_ph),
        "nx2": nx * nx,
        "nxnu": max(1, nx * nu),
        "sz_arg": max(k.sz_arg() for k in kernels),
        "sz_res": max(k.sz_res() for k in kernels),
        "sz_iw": max(1, *(k.sz_iw() for k in kernels)),
        "sz_w": max(1, *(k.sz_w() for k in kernels)),
        "x0": _fmt(x0v),
        "u0": _fmt(u0),
        "p0": _fmt(p0),
        "nx_or1": max(1, nx),
        "nu_or1": max(1, nu),
        "np_or1": max(1, npar),
        "names": ", ".join(c_string(_csv_field(s.name)) for s in system.states),
        "p_assume": ", ".join(str(_sym.assumption_bits(s)) for s in system.params) or "0",
        "p_names": ", ".join(c_string(s.name) for s in system.params) or "0",
        "x_assume": ", ".join(str(_sym.assumption_bits(s)) for s in system.states),
        "x_names": ", ".join(c_string(s.name) for s in system.states),
        "domain_check": _sym.c_domain_check(),
        "method": c_comment(method),
        "method_literal": c_string(method),
        "dt": repr(dt),
        "t_final": repr(t_final),
        "max_steps": f"{MAX_STEPS}.0",
        "every": every,
        "state_rows": _comment_rows([(f"x[{i}]", st.name) for i, st in enumerate(system.states)]),
        "input_rows": _comment_rows(
            [
                (f"u[{i}]", f"{u.name} (port {pt})")
                for i, (u, pt) in enumerate((u, pt.name) for pt in system.ports.values() for u in pt.inputs)
            ]
        ),
        "param_rows": _comment_rows([(f"p[{i}]", q.name) for i, q in enumerate(system.params)]),
        "status_rows": _status_rows(pre, _STATUS),
    }
    out = Path(directory)
    _write_sources(
        out,
        pre,
        kernels,
        (("integrators.h.in", f"{pre}.h"), ("integrators.c.in", f"{pre}.c"), ("main.c.in", f"{pre}_main.c")),
        subs,
        f"system {system.name!r}",
    )
    return GeneratedC(
        directory=out,
        prefix=pre,
        nx=nx,
        nu=nu,
        np=npar,
        header=out / f"{pre}.h",
        sources=(out / f"{pre}.c", out / f"{pre}_kernels.c"),
        main=out / f"{pre}_main.c",
    )


def _main_defaults(dt: float, t_final: float, every: int) -> tuple[float, float, int]:
    """The example main's defaults, checked: C gets finite numbers and a step count it can hold."""
    problems = []
    dtf, tf = float(dt), float(t_final)
    if not (math.isfinite(dtf) and dtf > 0):
        problems.append(f"dt = {dt!r}: expected a finite step size > 0")
    if not (math.isfinite(tf) and tf >= 0):
        problems.append(f"t_final = {t_final!r}: expected a finite time >= 0")
    if not problems and not tf / dtf + 0.5 <= MAX_STEPS:
        problems.append(f"dt = {dtf!r}, t_final = {tf!r}: more than {MAX_STEPS} steps")
    elif not problems:
        steps = math.floor(tf / dtf + 0.5)
        if abs(tf / dtf - steps) > 1e-9 * max(steps, 1):  # the main's own check (relative to a step)
            problems.append(
                f"t_final = {tf!r} is not a whole number of steps dt = {dtf!r} ({tf / dtf:g} steps)"
            )
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or not 1 <= every <= MAX_STEPS:
        problems.append(f"every = {every!r}: expected an integer in 1..{MAX_STEPS}")
    if problems:
        raise ExportError(problems, context="generate_c")
    return dtf, tf, int(every)


_OWN_MARKS = ("generated by phsym", "generated by CasADi")


def _owner_line(path: Path) -> str | None:
    """The first line of a phsym header without the version: it names what it was made for."""
    try:
        with path.open(encoding="utf-8", errors="replace") as fh:
            line = fh.readline()
    except OSError:
        return None
    return re.sub(r"\(generated by phsym[^)]*\)", "(generated by phsym)", line.rstrip("\n"))


def _write_sources(out: Path, pre: str, kernels, templates, subs: dict, owner: str) -> None:
    """CasADi's code for ``kernels`` as ``<pre>_kernels.c/.h`` (with the pragma) and each
    template of ``phsym/c`` filled with ``subs``: written into a temporary directory inside
    ``out``, then moved into place file by file (other files in ``out`` are left alone).

    Files are replaced only if phsym wrote them for the same ``owner`` (a system or template
    whose name gives the same prefix, e.g. ``a.b`` and ``a_b``, is refused, naming both).
    """
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out, prefix=".phsym-gen.") as tmpname:
        tmp = Path(tmpname)
        cg = ca.CodeGenerator(f"{pre}_kernels.c", {"with_header": True, "casadi_int": "long long int"})
        for k in kernels:
            cg.add(k)
        cg.generate(str(tmp) + "/")
        kc = tmp / f"{pre}_kernels.c"
        kc.write_text(_CASADI_PRAGMA + kc.read_text())
        for tpl, name in templates:
            text = resources.files("phsym").joinpath("c", tpl).read_text()
            (tmp / name).write_text(Template(text).substitute(subs))
        _check_replaceable(out, tmp, pre, owner)
        for f in sorted(tmp.iterdir()):
            f.replace(out / f.name)


def _check_replaceable(out: Path, tmp: Path, pre: str, owner: str) -> None:
    """Refuse to replace files that phsym did not write, or wrote for something else."""
    problems = []
    for f in sorted(tmp.iterdir()):
        old = out / f.name
        if not old.exists():
            continue
        try:
            head = old.read_bytes()[:600].decode("utf-8", "replace")
        except OSError as exc:
            problems.append(f"{old}: cannot be read ({exc})")
            continue
        if not any(mark in head for mark in _OWN_MARKS):
            problems.append(f"{old} was not written by phsym: not replaced")
    header = out / f"{pre}.h"
    old_line, new_line = _owner_line(header), _owner_line(tmp / f"{pre}.h")
    if not problems and old_line is not None and old_line != new_line:
        m = re.search(r"((?:pH system|network) '.*') \(generated by phsym", old_line)
        other = f"the {m.group(1)}" if m else f"the code of {header.name}"
        problems.append(
            f"{owner} and {other} already generated there both have the C prefix {pre!r}: "
            "pass a distinct prefix= or use another directory"
        )
    if problems:
        raise ExportError(problems, context=f"generating C for {owner} in {out}")


def _version() -> str:
    from . import __version__

    return __version__


class CIntegrator:
    """A compiled library of :func:`generate_c`, called through ctypes.

    Use :func:`load` to build (or reuse from the cache) and load it.
    """

    def __init__(self, gen: GeneratedC, library: Path) -> None:
        self.gen = gen
        self.library = library
        lib = ctypes.CDLL(str(library))
        pre = gen.prefix
        dp = ctypes.POINTER(ctypes.c_double)
        self._work_size = getattr(lib, f"{pre}_work_size")
        self._work_size.restype = ctypes.c_ulong
        self._init = getattr(lib, f"{pre}_init")
        self._rhs = getattr(lib, f"{pre}_rhs")
        self._rhs.argtypes = [dp, dp, dp, dp, ctypes.c_void_p]
        self._H = getattr(lib, f"{pre}_hamiltonian")
        self._H.argtypes = [dp, dp, ctypes.c_void_p]
        self._H.restype = ctypes.c_double
        self._sim = getattr(lib, f"{pre}_simulate")
        self._sim.argtypes = [
            ctypes.c_int,
            ctypes.c_double,
            ctypes.c_long,
            ctypes.c_long,
            dp,
            dp,
            dp,
            dp,
            dp,
            ctypes.c_void_p,
            ctypes.POINTER(ctypes.c_long),
        ]
        self._lib = lib

    def _work(self):
        buf = ctypes.create_string_buffer(int(self._work_size()))
        self._init(buf)
        return buf

    @staticmethod
    def _ptr(a: np.ndarray):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def _vec(self, v, n: int, label: str) -> np.ndarray:
        a = np.ascontiguousarray(np.asarray(v, dtype=float).reshape(-1))
        if a.size != n:
            raise ExportError(f"{label}: expected {n} values, found {a.size}")
        return a if n else np.zeros(1)

    def rhs(self, x, u, p) -> np.ndarray:
        """The vector field evaluated by the compiled kernel."""
        g = self.gen
        xv, uv, pv = self._vec(x, g.nx, "x"), self._vec(u, g.nu, "u"), self._vec(p, g.np, "p")
        out = np.zeros(g.nx)
        st = self._rhs(self._ptr(xv), self._ptr(uv), self._ptr(pv), self._ptr(out), self._work())
        if st:
            raise ExportError(f"rhs: {_STATUS.get(st, st)}")
        return out

    def hamiltonian(self, x, p) -> float:
        g = self.gen
        return float(
            self._H(self._ptr(self._vec(x, g.nx, "x")), self._ptr(self._vec(p, g.np, "p")), self._work())
        )

    def simulate(self, method: str, dt: float, nsteps: int, stride: int, x0, u, p, energy: bool = False):
        """Run ``nsteps`` fixed steps; returns (trajectory every ``stride`` steps, energy log
        or None, status code, steps done)."""
        if method not in METHODS:
            raise ExportError(f"method {method!r}: expected one of {sorted(METHODS)}")
        check_steps(dt, nsteps, stride)
        g = self.gen
        x = self._vec(x0, g.nx, "x0").copy()
        uv, pv = self._vec(u, g.nu, "u"), self._vec(p, g.np, "p")
        traj = np.zeros((nsteps // stride + 1, g.nx))
        elog = np.zeros((nsteps, 4)) if energy else None
        done = ctypes.c_long(0)
        st = self._sim(
            METHODS[method],
            float(dt),
            int(nsteps),
            int(stride),
            self._ptr(x),
            self._ptr(uv),
            self._ptr(pv),
            self._ptr(traj),
            self._ptr(elog) if elog is not None else None,
            self._work(),
            ctypes.byref(done),
        )
        return traj, elog, int(st), int(done.value)

    @staticmethod
    def status_message(code: int) -> str:
        return _STATUS.get(code, f"status {code}")


def _in_domain(s: Any) -> float:
    """A number in the declared domain of ``s`` (0, 1, -1, 2, ... the first that fits), for the
    example main's defaults when none are given."""
    for v in (0.0, 1.0, -1.0, 2.0, -2.0, 3.0, -3.0, 0.5, -0.5):
        if _sym.domain_violation(s, v) is None:
            return v
    raise ExportError(f"{s.name}: no default value in its declared domain; give one")


def load(
    system: PHSystem | VectorField,
    *,
    directory: str | Path | None = None,
    cache_dir: Path | None = None,
    flags: Sequence[str] | None = None,
    compiler: str | None = None,
) -> CIntegrator:
    """Generate, compile (or reuse an identical cached build) and load the C integrators."""
    from .build import STRICT_FLAGS

    tmp = None
    if directory is None:
        tmp = tempfile.mkdtemp(prefix="phsym-c-")
        directory = tmp
    try:
        # the library takes x0 and the parameters at run time; the example main (not built
        # here) gets defaults in the declared domains: with zeros and ones a state declared
        # positive or a parameter declared negative made every C integrator refuse the system
        x0 = [_in_domain(s) for s in system.states]
        params = [_in_domain(s) for s in system.params]
        gen = generate_c(system, directory, x0=x0, params=params)
        lib = compile_c(
            gen.sources,
            gen.prefix,
            flags=STRICT_FLAGS if flags is None else tuple(flags),
            compiler=compiler,
            cache_dir=cache_dir,
        )
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return CIntegrator(gen, lib)
