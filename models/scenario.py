"""Scenario files (TOML) for the paper's Section IV and its variants, and the simulation
driver behind ``phsym simulate`` / ``phsym reproduce``.

A scenario names a graph, the law and the conventions' options, Table I/II values, gains,
z*, the horizon and the integrator; optional tables add measurement noise (sample and hold)
and a robot failure (the robot stops, its edges drop). The closed loop is the *true* loop of
the law (:func:`phsym.models.formation.formation_template`, graph-templated, equal to
:func:`phsym.models.paper.formation_truth`), not the paper's claimed (26). With ``controller = "sil"``
the law runs instead as each robot's compiled controller at ``controller_rate`` Hz, in the loop
with the simulated plant (:func:`phsym.models.sil.run_scenario_sil`).

Every key is checked: unknown keys, wrong types and out-of-range values raise
:class:`ScenarioError` naming the key.
"""

from __future__ import annotations

import json
import math
import os
import re
import time
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import phsym as ph
from phsym.models import corrections, paper
from phsym.models.formation import LAWS, formation_template

__all__ = [
    "SCENARIO_DIR",
    "Run",
    "Scenario",
    "ScenarioError",
    "initial_state",
    "load_scenario",
    "memory_estimate",
    "parse_override",
    "run_scenario",
    "scenario_path",
    "summary",
]

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
REPORT_TIMES = (0.0, 1.0, 5.0, 10.0, 20.0, 40.0, 60.0)
GRID = 1e-3  # the objective grid (conventions: 1 ms or finer)
INTEGRATORS = ("cvodes", "idas", "c_rk4", "c_implicit")
PHYSICAL = ("m", "I_cm", "d_f", "d_phi", "d")
GAINS = ("k_phi", "v_star", "kf_x", "kf_y", "df_x", "df_y", "kc_x", "kc_y", "kd_x", "kd_y")
CONTROLLERS = ("continuous", "sil")  # the law in continuous time, or compiled per robot in the loop
CONTROLLER_REALS = ("double", "float")
CONTROLLER_METHODS = ("implicit_euler", "discrete_gradient", "exact")
MAX_SIL_ROBOTS = 20  # SIL builds one symbolic controller per robot and calls each through ctypes


class ScenarioError(ph.PHSymError, ValueError):
    """A scenario file or override that is not valid; the message names the key."""


def _num(key: str, v: Any, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(f"{key}: expected a number, found {type(v).__name__} {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ScenarioError(f"{key}: expected a finite number, found {v!r}")
    if positive and x <= 0:
        raise ScenarioError(f"{key}: expected a positive number, found {v!r}")
    if nonneg and x < 0:
        raise ScenarioError(f"{key}: expected a number >= 0, found {v!r}")
    return x


def _int(key: str, v: Any, least: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ScenarioError(f"{key}: expected an integer, found {type(v).__name__} {v!r}")
    if v < least:
        raise ScenarioError(f"{key}: expected an integer >= {least}, found {v}")
    return v


def _str(key: str, v: Any, allowed: Sequence[str]) -> str:
    if not isinstance(v, str) or v not in allowed:
        raise ScenarioError(f"{key}: expected one of {list(allowed)}, found {v!r}")
    return v


_NAME = re.compile(r"[A-Za-z0-9_-]+")
MAX_STEPS = 10**9  # fixed-step integrators: at most this many steps of dt per run
MAX_STRIDE = 10**6  # dt >= 1 ms / 10**6 = 1 ns


def _grid_count(key: str, x: float, unit: float = GRID, what: str = "1 ms") -> int:
    """``x / unit`` as an integer >= 1 (``x`` a positive multiple of ``unit``), else an error
    naming ``key``; the tolerance is relative, so tiny values (1e-13) are not taken for 0."""
    r = x / unit
    k = round(r)
    if k < 1 or abs(r - k) > 1e-9 * max(1.0, r):
        raise ScenarioError(f"{key}: expected a positive multiple of {what}, found {x!r}")
    return k


def _list(key: str, v: Any, n: int | None = None) -> list[float]:
    if not isinstance(v, list):
        raise ScenarioError(f"{key}: expected a list of numbers, found {type(v).__name__} {v!r}")
    out = [_num(f"{key}[{i}]", x) for i, x in enumerate(v)]
    if n is not None and len(out) != n:
        raise ScenarioError(f"{key}: expected {n} values (one per robot), found {len(out)}")
    return out


@dataclass(frozen=True)
class Noise:
    """Gaussian position-measurement noise, sampled and held at ``rate`` Hz."""

    std: float = 0.0
    rate: float = 100.0
    seed: int = 0


@dataclass(frozen=True)
class Failure:
    """At ``time`` robot ``robot`` (1-based) stops and its edges drop."""

    time: float
    robot: int


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see the README for the keys)."""

    name: str
    graph: str
    robots: int
    law: str
    friction: str
    feedforward: str
    potential: str
    t_final: float
    report_times: tuple[float, ...]
    integrator: str
    dt: float
    rtol: float
    atol: float
    sample_dt: float
    values: Mapping[str, float]
    zstar: tuple[tuple[float, float], ...]
    q_x: tuple[float, ...]
    q_y: tuple[float, ...]
    phi: tuple[float, ...]
    noise: Noise | None = None
    failure: Failure | None = None
    source: str = ""
    controller: str = "continuous"
    controller_rate: float = 100.0
    controller_real: str = "double"
    controller_method: str = "implicit_euler"

    @property
    def graph_obj(self) -> ph.Graph:
        return ph.Graph.line(self.robots) if self.graph == "line" else ph.Graph.ring(self.robots)

    def template(self) -> ph.NetworkTemplate:
        if corrections.is_corrected(self.law):  # issue 18: the candidate corrections
            return corrections.corrected_template(
                self.law, self.friction, self.potential, self.feedforward, True, self.noise is not None
            )
        return formation_template(
            self.law,
            self.friction,
            self.potential,
            self.feedforward,
            references=True,
            noise=self.noise is not None,
        )


_TOP = {
    "name",
    "description",
    "graph",
    "robots",
    "law",
    "friction",
    "feedforward",
    "potential",
    "t_final",
    "report_times",
    "integrator",
    "dt",
    "rtol",
    "atol",
    "sample_dt",
    "phi_star",
    "zstar",
    "spacing",
    "initial",
    "noise",
    "failure",
    "controller",
    "controller_rate",
    "controller_real",
    "controller_method",
    *PHYSICAL,
    *GAINS,
}
_INITIAL = {"q_x", "q_y", "phi", "layout", "perturbation", "heading_spread", "seed"}
_NOISE = {"std", "rate", "seed"}
_FAILURE = {"time", "robot"}


def _polygon(n: int, side: float) -> np.ndarray:
    """Vertices of a regular n-gon with the given side, counter-clockwise, centred at 0."""
    radius = side / (2 * math.sin(math.pi / n))
    ang = 2 * math.pi * np.arange(n) / n - math.pi / 2
    return radius * np.stack([np.cos(ang), np.sin(ang)], 1)


def _validate(raw: Mapping[str, Any], source: str) -> Scenario:
    unknown = sorted(set(raw) - _TOP)
    if unknown:
        raise ScenarioError(f"unknown keys {unknown}; known: {sorted(_TOP)}")
    for tbl, keys in (("initial", _INITIAL), ("noise", _NOISE), ("failure", _FAILURE)):
        if tbl in raw:
            if not isinstance(raw[tbl], Mapping):
                raise ScenarioError(f"{tbl}: expected a table, found {raw[tbl]!r}")
            bad = sorted(set(raw[tbl]) - keys)
            if bad:
                raise ScenarioError(f"unknown keys {[f'{tbl}.{k}' for k in bad]}; known: {sorted(keys)}")
    name = raw.get("name", Path(source).stem or "scenario")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        # the name is a directory under --out (generate, reproduce): no separators, no '..'
        raise ScenarioError(
            f"name: expected an identifier of letters, digits, '_' and '-' (it names the output "
            f"directory), found {name!r}"
        )
    if "description" in raw and not isinstance(raw["description"], str):
        raise ScenarioError(f"description: expected a string, found {raw['description']!r}")
    graph = _str("graph", raw.get("graph", "line"), ("line", "ring"))
    robots = _int("robots", raw.get("robots", 3), 2 if graph == "line" else 3)
    law = _str("law", raw.get("law", "24"), (*LAWS, *corrections.LAWS))
    friction = _str("friction", raw.get("friction", "physical"), paper.FRICTIONS)
    feedforward = _str("feedforward", raw.get("feedforward", "compensate"), paper.FEEDFORWARDS)
    potential = _str("potential", raw.get("potential", "logcosh"), paper.POTENTIALS)
    t_final = _num("t_final", raw.get("t_final", 60.0), positive=True)
    rt = raw.get("report_times", [t for t in REPORT_TIMES if t <= t_final])
    report = _list("report_times", rt)
    bad = [t for t in report if not 0 <= t <= t_final]
    if bad:
        raise ScenarioError(f"report_times: {bad} lie outside [0, t_final = {t_final}]")
    n_grid = _grid_count("t_final", t_final)
    integ = _str("integrator", raw.get("integrator", "cvodes"), INTEGRATORS)
    dt = _num("dt", raw.get("dt", 1e-3), positive=True)
    stride = GRID / dt
    if dt > GRID or stride > MAX_STRIDE or abs(stride - round(stride)) > 1e-9 * stride:
        raise ScenarioError(
            f"dt: expected 1 ms divided by an integer of at most {MAX_STRIDE:.0e} (the objective grid), "
            f"found {dt!r}"
        )
    if integ in ("c_rk4", "c_implicit") and n_grid * round(stride) > MAX_STEPS:
        raise ScenarioError(
            f"dt: t_final / dt = {n_grid * round(stride):.3g} steps of {integ}, more than {MAX_STEPS:.0e}; "
            "raise dt or shorten t_final"
        )
    rtol = _num("rtol", raw.get("rtol", 1e-8), positive=True)
    atol = _num("atol", raw.get("atol", 1e-10), positive=True)
    sample_dt = _num("sample_dt", raw.get("sample_dt", 0.01), positive=True)
    if _grid_count("sample_dt", sample_dt) > n_grid:
        raise ScenarioError(f"sample_dt: {sample_dt} is longer than t_final = {t_final}")
    off = [t for t in report if abs(t / sample_dt - round(t / sample_dt)) > 1e-9]
    if off:
        raise ScenarioError(f"report_times: {off} are not multiples of sample_dt = {sample_dt}")
    values: dict[str, float] = {}
    defaults = {
        "m": 0.167,
        "I_cm": 9.69e-5,
        "d_f": 2.0,
        "d_phi": 0.2,
        "d": 0.06,
        "k_phi": 0.1,
        "v_star": 0.2,
        **{g: v for g, v in zip(GAINS[2:], (2, 2, 1, 1, 3, 3, 1, 1), strict=True)},
    }
    for k in (*PHYSICAL, *GAINS):
        values[k] = _num(k, raw.get(k, defaults[k]), positive=True)
    values["phi_star"] = _num("phi_star", raw.get("phi_star", math.pi / 2))
    M = robots - 1 if graph == "line" else robots
    zs = raw.get("zstar", "polygon")
    if "spacing" in raw and zs != "polygon":
        raise ScenarioError("spacing: applies to zstar = 'polygon' only; zstar is given explicitly")
    spacing = _num("spacing", raw.get("spacing", 0.3), positive=True)
    if zs == "polygon":
        g = ph.Graph.line(robots) if graph == "line" else ph.Graph.ring(robots)
        if graph == "line":  # a line along x, spacing apart
            zstar = tuple((spacing, 0.0) for _ in range(M))
        else:
            P = _polygon(robots, spacing)
            zstar = tuple(
                (float(P[h][0] - P[t][0]), float(P[h][1] - P[t][1]))
                for h, t in zip(g.head, g.tail, strict=True)
            )
    elif isinstance(zs, list):
        if len(zs) != M:
            raise ScenarioError(f"zstar: expected {M} pairs (one per edge of the {graph}), found {len(zs)}")
        pairs = [_list(f"zstar[{j}]", z, 2) for j, z in enumerate(zs)]  # each of length 2
        zstar = tuple((a, b) for a, b in pairs)
    else:
        raise ScenarioError(f"zstar: expected a list of [x, y] pairs or 'polygon', found {zs!r}")
    init = raw.get("initial", {"layout": "formation"})
    layout = _str(
        "initial.layout",
        init.get("layout", "explicit" if "q_x" in init else "formation"),
        ("explicit", "formation"),
    )
    other = {
        "explicit": ("layout", "q_x", "q_y", "phi"),
        "formation": ("layout", "perturbation", "heading_spread", "seed"),
    }[layout]
    extra = sorted(set(init) - set(other))
    if extra:
        raise ScenarioError(
            f"{[f'initial.{k}' for k in extra]}: do not apply to initial.layout = {layout!r} "
            f"(its keys: {[f'initial.{k}' for k in other[1:]]})"
        )
    if layout == "explicit":
        missing = [k for k in ("q_x", "q_y", "phi") if k not in init]
        if missing:
            raise ScenarioError(f"initial: missing {[f'initial.{k}' for k in missing]}")
        qx = _list("initial.q_x", init["q_x"], robots)
        qy = _list("initial.q_y", init["q_y"], robots)
        ph0 = _list("initial.phi", init["phi"], robots)
    else:
        # the desired formation (front ends at z*, chained from robot 1), perturbed (seeded)
        pert = _num("initial.perturbation", init.get("perturbation", 0.05), nonneg=True)
        spread = _num("initial.heading_spread", init.get("heading_spread", 0.3), nonneg=True)
        seed = _int("initial.seed", init.get("seed", 0), 0)
        rng = np.random.default_rng(seed)
        pos = np.zeros((robots, 2))
        g = ph.Graph.line(robots) if graph == "line" else ph.Graph.ring(robots)
        for j in range(robots - 1):  # the first robots-1 edges chain 1 -> 2 -> ... -> N
            pos[g.head[j]] = pos[g.tail[j]] + np.array(zstar[j])
        pos += rng.uniform(-pert, pert, size=pos.shape)
        ph0 = list(values["phi_star"] + rng.uniform(-spread, spread, size=robots))
        d = values["d"]
        qx = list(pos[:, 0] - d * np.cos(ph0))  # the front end sits at the formation point
        qy = list(pos[:, 1] - d * np.sin(ph0))
    noise = None
    if "noise" in raw:
        n = raw["noise"]
        noise = Noise(
            std=_num("noise.std", n.get("std", 1e-3), nonneg=True),
            rate=_num("noise.rate", n.get("rate", 100.0), positive=True),
            seed=_int("noise.seed", n.get("seed", 0), 0),
        )
        hold = 1.0 / noise.rate
        r = hold / GRID
        if round(r) < 1 or abs(r - round(r)) > 1e-9 * max(1.0, r):
            raise ScenarioError(
                f"noise.rate: the hold period 1/rate must be a positive multiple of 1 ms "
                f"(rate <= 1000 Hz, 1000/rate an integer), found rate = {noise.rate!r} (1/rate = {hold:g} s)"
            )
    failure = None
    if "failure" in raw:
        f = raw["failure"]
        if "time" not in f or "robot" not in f:
            raise ScenarioError("failure: expected failure.time and failure.robot")
        ft = _num("failure.time", f["time"])
        r = ft / GRID
        if not 0 < ft <= t_final or round(r) < 1 or abs(r - round(r)) > 1e-9 * max(1.0, r):
            raise ScenarioError(
                f"failure.time: expected a multiple of 1 ms in [1 ms, t_final = {t_final}], found {ft!r}"
            )
        fr = _int("failure.robot", f["robot"], 1)
        if fr > robots:
            raise ScenarioError(f"failure.robot: expected 1..{robots}, found {fr}")
        if graph != "ring" or robots < 4:
            raise ScenarioError("failure: needs a ring of at least 4 robots (the rest must stay connected)")
        failure = Failure(ft, fr)
    ctrl = _controller_keys(raw, law, robots, integ, failure)
    return Scenario(
        name=name,
        graph=graph,
        robots=robots,
        law=law,
        friction=friction,
        feedforward=feedforward,
        potential=potential,
        t_final=t_final,
        report_times=tuple(report),
        integrator=integ,
        dt=dt,
        rtol=rtol,
        atol=atol,
        sample_dt=sample_dt,
        values=values,
        zstar=zstar,
        q_x=tuple(map(float, qx)),
        q_y=tuple(map(float, qy)),
        phi=tuple(map(float, ph0)),
        noise=noise,
        failure=failure,
        source=source,
        **ctrl,
    )


def _controller_keys(raw: Mapping[str, Any], law: str, robots: int, integ: str, failure) -> dict:
    """``controller`` and, for ``controller = "sil"``, its ``controller_*`` keys, checked."""
    ctrl = _str("controller", raw.get("controller", "continuous"), CONTROLLERS)
    keys = ("controller_rate", "controller_real", "controller_method")
    if ctrl != "sil":
        given = [k for k in keys if k in raw]
        if given:
            raise ScenarioError(f"{given}: apply to controller = 'sil' only; controller is {ctrl!r}")
        return {"controller": ctrl}
    rate = _num("controller_rate", raw.get("controller_rate", 100.0), positive=True)
    r = 1.0 / (rate * GRID)
    if round(r) < 1 or abs(r - round(r)) > 1e-9 * max(1.0, r):
        raise ScenarioError(
            "controller_rate: the sampling period 1/rate must be a positive multiple of 1 ms "
            f"(rate <= 1000 Hz, 1000/rate an integer), found {raw['controller_rate']!r}"
        )
    real = _str("controller_real", raw.get("controller_real", "double"), CONTROLLER_REALS)
    method = _str("controller_method", raw.get("controller_method", "implicit_euler"), CONTROLLER_METHODS)
    if law != "24":
        why = "uses the relative velocities, which no robot measures" if law == "20" else "is not law (24)"
        raise ScenarioError(
            f"controller: 'sil' runs each robot's controller of law (24); law = {law!r} {why}"
        )
    if failure is not None:
        raise ScenarioError("failure: controller = 'sil' does not simulate a robot failure; remove [failure]")
    if integ not in ("cvodes", "idas"):
        raise ScenarioError(
            f"integrator: controller = 'sil' integrates the plant with cvodes or idas, found {integ!r} "
            "(set integrator = 'cvodes')"
        )
    if robots > MAX_SIL_ROBOTS:
        raise ScenarioError(
            f"robots: controller = 'sil' builds one controller per robot, at most {MAX_SIL_ROBOTS}; "
            f"found {robots}"
        )
    return {"controller": ctrl, "controller_rate": rate, "controller_real": real, "controller_method": method}


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` with the value read as TOML (``kf_x=3``, ``report_times=[0, 1, 5]``);
    a bare word that is not TOML (``friction=as_printed``) is taken as a string.

    Examples
    --------
    >>> parse_override("report_times=[0, 1, 5]"), parse_override("friction=as_printed")
    (('report_times', [0, 1, 5]), ('friction', 'as_printed'))
    """
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected key=value")
    key, value = (s.strip() for s in text.split("=", 1))
    if not key:
        raise ScenarioError(f"--set {text!r}: empty key")
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        if not value or any(c in value for c in "[]{}\"'=,"):
            raise ScenarioError(f"--set {key}: {value!r} is not a TOML value") from None
        parsed = value
    return key, parsed


def scenario_path(spec: str | Path) -> Path:
    """The file of a scenario given by path or by bundled name (``line`` ->
    ``models/scenarios/line.toml``)."""
    path = Path(spec)
    if not path.suffix and not path.exists():
        path = SCENARIO_DIR / f"{spec}.toml"
    if not path.is_file():
        known = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
        raise ScenarioError(f"scenario {str(spec)!r}: no such file (bundled scenarios: {known})")
    return path


def load_scenario(spec: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """A scenario by file path or by name (``line`` -> ``models/scenarios/line.toml``), with
    ``key=value`` overrides (dotted keys reach tables: ``noise.std=0.002``)."""
    path = scenario_path(spec)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML ({exc})") from None
    for item in overrides:
        key, value = parse_override(item)
        parts = key.split(".")
        if len(parts) == 1:
            if key not in _TOP or key in ("initial", "noise", "failure"):
                raise ScenarioError(
                    f"--set {key}: unknown key; known: {sorted(_TOP - {'initial', 'noise', 'failure'})}"
                )
            raw[key] = value
        elif len(parts) == 2 and parts[0] in ("initial", "noise", "failure"):
            allowed = {"initial": _INITIAL, "noise": _NOISE, "failure": _FAILURE}[parts[0]]
            if parts[1] not in allowed:
                raise ScenarioError(
                    f"--set {key}: unknown key; known: {sorted(f'{parts[0]}.{k}' for k in allowed)}"
                )
            raw.setdefault(parts[0], {})[parts[1]] = value
        else:
            raise ScenarioError(f"--set {key}: unknown key")
    return _validate(raw, str(path))


# ---------------------------------------------------------------------------- simulation


def initial_state(sc: Scenario, net: ph.Network) -> np.ndarray:
    """Table II (or the generated layout) in the closed-loop coordinates: qbar(0) = 0,
    pbar(0) = -M v* (p(0) = 0), zbar(0) = z(0) - z*, z^d(0) = 0, q*(0) = q(0)."""
    v = sc.values
    qx, qy, phi = (np.array(a) for a in (sc.q_x, sc.q_y, sc.phi))
    r = np.stack([qx + v["d"] * np.cos(phi), qy + v["d"] * np.sin(phi)], 1)
    g = net.graph
    x: dict[str, Any] = {}
    for i in range(sc.robots):
        k = i + 1
        x |= {f"qbar_x_{k}": 0.0, f"qbar_y_{k}": 0.0, f"phibar_{k}": phi[i] - v["phi_star"]}
        x |= {f"pbar_f_{k}": -v["m"] * v["v_star"], f"pbar_phi_{k}": 0.0}
        x |= {f"ref_x_{k}": qx[i], f"ref_y_{k}": qy[i]}
    for j, (h, t) in enumerate(zip(g.head, g.tail, strict=True)):
        z = r[h] - r[t]
        x |= {f"zbar_x_{j + 1}": z[0] - sc.zstar[j][0], f"zbar_y_{j + 1}": z[1] - sc.zstar[j][1]}
        x |= {f"zd_x_{j + 1}": 0.0, f"zd_y_{j + 1}": 0.0}
    if corrections.is_corrected(sc.law):
        x |= corrections.initial_overrides(sc, net)
    return np.array([x[n] for n in net.state_names])


@dataclass(frozen=True)
class _Segment:
    """One graph over one time interval: the network, which original robots/edges it holds."""

    net: ph.Network
    robots: list[int]  # original 0-based robot index of each node
    edges: list[int]  # original 0-based edge index of each edge
    t0: float
    t1: float


class _Stepper:
    """Advances a network state by a number of 1 ms grid intervals and returns the grid states.

    SUNDIALS (``cvodes``, ``idas``) integrate the network's CasADi ODE expanded to SX: the MX
    graph of the mapped kernels, differentiated by the integrator for its Jacobian, grows much
    faster than linearly in N (``ring_N`` at N = 5000 needed several GB); the SX expression is
    linear in N. CasADi's per-step evaluation warnings and SUNDIALS' internal warnings are off
    (a blow-up printed >100,000 lines); a failure raises one :class:`phsym.IntegratorError`
    with the absolute simulation time, found by re-running the failed chunk 1 ms at a time.
    """

    def __init__(self, sc: Scenario, net: ph.Network, p: np.ndarray) -> None:
        self.sc, self.net, self.p = sc, net, p
        self.cas = ph.network_casadi(net)  # H and dH/dt on the samples; the ODE for SUNDIALS
        if sc.integrator in ("cvodes", "idas"):
            import casadi as ca

            x = ca.SX.sym("x", net.n)
            q = ca.SX.sym("q", len(p))
            f = self.cas.f.expand()  # SX: memory and time linear in N
            self._dae = {"x": x, "p": q, "ode": f(x, ca.SX(0, 1), q)}
            self._ca = ca
            self._F: dict[int, Any] = {}
        else:
            self.lib = ph.load_network(net)
        self.steps = 0

    def _sundials(self, k: int) -> Any:
        if k not in self._F:
            if len(self._F) >= 2:  # the regular piece and one remainder: drop the oldest
                self._F.pop(next(iter(self._F)))
            sc = self.sc
            opts = {
                "abstol": sc.atol,
                "reltol": sc.rtol,
                "max_num_steps": 1_000_000,
                "disable_internal_warnings": True,  # SUNDIALS' "t + h = t" and similar, per step
                "show_eval_warnings": False,  # CasADi's "Inf detected for output ode", per call
            }
            grid = [GRID * (i + 1) for i in range(k)]
            self._F[k] = self._ca.integrator("seg", sc.integrator, self._dae, 0.0, grid, opts)
        return self._F[k]

    def _call(self, k: int, x: np.ndarray) -> np.ndarray:
        """The k grid states after ``x`` (k x n), evaluated into a NumPy buffer: converting
        CasADi's n x k DM output costs ~70 bytes per value (900 kB per robot per 1 s chunk)."""
        x0 = np.ascontiguousarray(x, dtype=float)
        p = np.ascontiguousarray(self.p, dtype=float)
        out = np.empty((k, x0.size))  # row-major k x n is CasADi's column-major n x k
        buf, evaluate = self._sundials(k).buffer()
        buf.set_arg(0, memoryview(x0))  # type: ignore[arg-type]  # numpy stubs give ndarray __buffer__ only for Python >= 3.12
        buf.set_arg(2, memoryview(p))  # type: ignore[arg-type]  # numpy stubs give ndarray __buffer__ only for Python >= 3.12
        buf.set_res(0, memoryview(out))  # type: ignore[arg-type]  # numpy stubs give ndarray __buffer__ only for Python >= 3.12
        evaluate()  # raises RuntimeError on failure
        return out

    def _locate(self, x: np.ndarray, k: int, t0: float) -> tuple[float, str]:
        """Re-run a failed SUNDIALS chunk one grid interval at a time: the last grid time
        reached with a finite state, and the integrator's message for the next interval."""
        xi = x
        for i in range(k):
            try:
                xn = self._call(1, xi)[0]
            except RuntimeError as exc:
                return t0 + i * GRID, str(exc).strip().splitlines()[-1]
            if not np.all(np.isfinite(xn)):
                return t0 + i * GRID, "the state is not finite"
            xi = xn
        return t0 + k * GRID, "no failure when re-run 1 ms at a time"

    def advance(self, x: np.ndarray, k: int, t0: float = 0.0) -> np.ndarray:
        """States at the k grid points after x (k x n); ``t0`` is the time of ``x`` (for the
        error message: an :class:`phsym.IntegratorError` names the absolute time of a failure)."""
        sc = self.sc
        if sc.integrator in ("cvodes", "idas"):
            try:
                X = self._call(k, x)
            except RuntimeError as exc:
                msg = str(exc).strip().splitlines()[-1]
                t_ok, why = self._locate(x, k, t0)
                raise ph.IntegratorError(
                    f"{sc.integrator} failed between t = {t_ok:.6g} s and {t_ok + GRID:.6g} s "
                    f"(reached t = {t_ok:.6g} s): {why if t_ok < t0 + k * GRID else msg}"
                ) from None
        else:
            method = "implicit" if sc.integrator == "c_implicit" else "rk4"
            stride = round(GRID / sc.dt)
            traj, st, done, _ = self.lib.simulate(method, sc.dt, k * stride, stride, x, self.p)
            if st:
                t_fail = t0 + done * sc.dt
                raise ph.IntegratorError(
                    f"{sc.integrator} (dt = {sc.dt:g}) failed at t = {t_fail:.6g} s "
                    f"(after {self.steps * stride + done} steps): {self.lib.status_message(st)}"
                )
            X = traj[1:]
        bad = ~np.all(np.isfinite(X), axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise ph.IntegratorError(
                f"{sc.integrator}: the state is not finite at t = {t0 + (i + 1) * GRID:.6g} s "
                f"(finite at t = {t0 + i * GRID:.6g} s)"
            )
        self.steps += k
        return X


class _NoisyRun:
    """Advances a network whose robots measure their positions with errors: the errors are
    the template's node inputs ``noise_x_<i>, noise_y_<i>``
    (:func:`phsym.models.formation.formation_template`),
    drawn for every robot at every hold boundary from ``g0`` (the same stream as before: per
    hold, per robot, x then y) and given to :func:`phsym.simulate` as a zero-order-hold
    :class:`phsym.Samples`, one call per piece of whole holds. The interface of
    :class:`_Stepper` (``advance``, ``cas``, ``sc``), and :meth:`inputs`: the held errors at
    grid points, as the samples' ``H`` and ``dH/dt`` see them (the hold ending there; zero at
    t = 0)."""

    def __init__(self, sc: Scenario, net: ph.Network, p: np.ndarray, rng: Any, hold: int, g0: int) -> None:
        if sc.noise is None:
            raise ScenarioError(f"{sc.name}: no noise to draw")
        self.sc, self.net, self.p, self.rng, self.hold, self.g0 = sc, net, p, rng, hold, g0
        self.cas = ph.network_casadi(net)
        self.std = sc.noise.std
        names = [u.name for u in net.inputs]
        N = net.graph.n_nodes
        # column of each (robot, axis) draw in the network's input vector
        self._cols = np.array([[names.index(f"noise_{ax}_{i + 1}") for ax in "xy"] for i in range(N)])
        self.draws = np.zeros((0, net.n_u))  # one row per hold from g0
        if sc.integrator in ("cvodes", "idas"):
            make = ph.Cvodes if sc.integrator == "cvodes" else ph.Idas
            self.strategy: Any = make(rtol=sc.rtol, atol=sc.atol, max_num_steps=1_000_000)
        else:
            self.strategy = ph.CFixedStep("implicit" if sc.integrator == "c_implicit" else "rk4", dt=sc.dt)
        self.steps = 0

    def advance(self, x: np.ndarray, k: int, t0: float = 0.0) -> np.ndarray:
        """States at the k grid points after x (k x n); ``t0``, the time of ``x``, is on a hold boundary."""
        gi = round(t0 / GRID)
        n_c = -(-k // self.hold)
        new = self.rng.normal(0.0, self.std, (n_c, self.net.graph.n_nodes, 2))
        vals = np.zeros((n_c, self.net.n_u))
        vals[:, self._cols.reshape(-1)] = new.reshape(n_c, -1)
        self.draws = np.vstack([self.draws, vals])
        times = np.append((gi + self.hold * np.arange(n_c)) * GRID, (gi + k) * GRID)
        held = ph.Samples(times, np.vstack([vals, vals[-1:]]), hold="zoh")
        grid = (gi + np.arange(k + 1)) * GRID
        res = ph.simulate(self.net, x, grid, params=self.p.tolist(), inputs=held, integrator=self.strategy)
        self.steps += k
        return res.x[1:]

    def inputs(self, grid_idx: np.ndarray) -> np.ndarray:
        """The held errors at the grid points ``grid_idx`` (n_u x K): those of the hold that ends
        there (the integrated value: left-continuous), zero at the scenario's start."""
        c = (np.asarray(grid_idx) - 1 - self.g0) // self.hold
        out = np.zeros((self.net.n_u, len(c)))
        ok = c >= 0
        out[:, ok] = self.draws[c[ok]].T
        return out


PIECE_VALUES = 2**21  # at most this many grid-state values (16 MB) from one integrator call


def _piece(chunk: int, n: int) -> int:
    """Grid intervals per integrator call: the largest divisor of ``chunk`` (the noise hold,
    or 1 s) with at most :data:`PIECE_VALUES` values of the n states, so pieces tile chunks."""
    cap = max(1, PIECE_VALUES // max(n, 1))
    return max(d for d in range(1, min(chunk, cap) + 1) if chunk % d == 0)


@dataclass(frozen=True)
class Run:
    """A simulated scenario: samples every ``sample_dt`` (per robot / per edge arrays with
    NaN where a robot or edge is not part of the network), objective bookkeeping on the 1 ms
    grid, and timing."""

    scenario: Scenario
    t: np.ndarray
    signals: dict[str, np.ndarray]  # name -> (K, robots) or (K, edges) or (K,)
    met_at: dict[str, float | None]
    final_error: dict[str, float]
    max_dHdt: float
    wall_time: float
    failed_robot: int | None = None
    notes: list[str] = field(default_factory=list)


def _segments(sc: Scenario) -> list[_Segment]:
    tmpl = sc.template()
    g = sc.graph_obj
    if sc.failure is None:
        return [_Segment(tmpl.on(g), list(range(sc.robots)), list(range(g.n_edges)), 0.0, sc.t_final)]
    k = sc.failure.robot - 1
    keep_r = [i for i in range(sc.robots) if i != k]
    keep_e = [j for j in range(g.n_edges) if k not in (g.head[j], g.tail[j])]
    pos = {r: i for i, r in enumerate(keep_r)}
    g2 = ph.Graph(len(keep_r), tuple(pos[g.head[j]] for j in keep_e), tuple(pos[g.tail[j]] for j in keep_e))
    return [
        _Segment(tmpl.on(g), list(range(sc.robots)), list(range(g.n_edges)), 0.0, sc.failure.time),
        _Segment(tmpl.on(g2), keep_r, keep_e, sc.failure.time, sc.t_final),
    ]


# Measured peak resident memory of ring_N runs (t_final = 1 s, N = 2000 and 5000), per robot:
# cvodes 38 kB (the SX ODE, its sparse Jacobian, integrator work for one piece), c_implicit 8 kB.
BYTES_PER_ROBOT = {"cvodes": 40_000, "idas": 40_000, "c_rk4": 10_000, "c_implicit": 10_000}
BASE_BYTES = 250_000_000  # Python, NumPy, CasADi, the compiled kernels


def memory_estimate(sc: Scenario) -> int:
    """Bytes a run of ``sc`` needs, roughly: the measured cost per robot of its integrator
    (:data:`BYTES_PER_ROBOT`) plus the sampled signals (every ``sample_dt``, 9 values per
    robot and edge, held three times over while ``phsym simulate`` writes them)."""
    K = round(sc.t_final / sc.sample_dt) + 1
    signals = K * (5 * sc.robots + 4 * len(sc.zstar) + 2) * 8 * 3
    return BASE_BYTES + BYTES_PER_ROBOT[sc.integrator] * sc.robots + signals


def _available_memory() -> int | None:
    """Bytes of memory available to a new run (``MemAvailable``; else free pages), or None."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def run_scenario(sc: Scenario, progress: bool = False) -> Run:
    """Simulate ``sc`` and evaluate the objectives of (4) on the 1 ms grid.

    "Met at" is the first grid time from which the error stays within 1 % of the target
    (conventions) to the end, for every robot (heading, velocity) or edge (formation) in
    the network at that time; None if the final sample violates it. ``controller = "sil"``
    runs :func:`phsym.models.sil.run_scenario_sil` instead."""
    if sc.controller == "sil":
        from phsym.models.sil import run_scenario_sil  # phsym.models.sil uses this module's Run

        return run_scenario_sil(sc)
    need, avail = memory_estimate(sc), _available_memory()
    if avail is not None and need > avail:
        raise ph.IntegratorError(
            f"{sc.name}: needs about {need / 1e9:.1f} GB ({sc.robots} robots with {sc.integrator}: "
            f"~{BYTES_PER_ROBOT[sc.integrator] / 1e3:.0f} kB per robot, plus the signals sampled every "
            f"{sc.sample_dt:g} s), {avail / 1e9:.1f} GB available: not started; lower robots or "
            "t_final, raise sample_dt, or use c_implicit"
        )
    start = time.perf_counter()
    v = sc.values
    segs = _segments(sc)
    N, M = sc.robots, len(sc.zstar)
    n_grid = round(sc.t_final / GRID)
    every = round(sc.sample_dt / GRID)
    K = n_grid // every + 1
    names = ("q_x", "q_y", "phi", "v_f", "v_phi")
    sig: dict[str, np.ndarray] = {k: np.full((K, N), np.nan) for k in names}
    sig |= {k: np.full((K, M), np.nan) for k in ("z_x", "z_y", "zd_x", "zd_y")}
    sig["H"] = np.full(K, np.nan)
    sig["dHdt"] = np.full(K, np.nan)
    last_bad = {"heading": -GRID, "velocity": -GRID, "formation": -GRID}  # last violation
    ever_bad = {"heading": True, "velocity": True, "formation": True}
    zs = np.array(sc.zstar)
    znorm = np.linalg.norm(zs, axis=1)
    rng = np.random.default_rng(sc.noise.seed) if sc.noise else None
    hold = round(1.0 / (sc.noise.rate * GRID)) if sc.noise else None
    x: np.ndarray | None = None
    stopped: dict[str, Any] = {}
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_grid, desc=sc.name, unit="ms")
    try:
        for s_i, seg in enumerate(segs):
            net = seg.net
            idx = {n: i for i, n in enumerate(net.state_names)}
            p = net.param_vector({s.name: v[s.name] for s in net.params})
            stepper: _Stepper | _NoisyRun
            if rng is not None and hold is not None:  # the errors as a held input of ph.simulate
                stepper = _NoisyRun(sc, net, p, rng, hold, round(seg.t0 / GRID))
            else:
                stepper = _Stepper(sc, net, p)
            if x is None:
                x = initial_state(sc, net)
            else:  # carry the surviving robots' and edges' states over
                prev = segs[s_i - 1]
                old_idx = {n: i for i, n in enumerate(prev.net.state_names)}
                xn = np.zeros(net.n)
                nkern, ekern = net.template.node, net.template.edge
                if not isinstance(nkern, ph.NodeKernel) or not isinstance(ekern, ph.EdgeKernel):
                    raise ScenarioError(f"{sc.name}: a failure needs one node and one edge kernel")
                for new_i, r in enumerate(seg.robots):
                    for s in nkern.states:
                        xn[idx[f"{s.name}_{new_i + 1}"]] = x[old_idx[f"{s.name}_{prev.robots.index(r) + 1}"]]
                for new_j, e in enumerate(seg.edges):
                    for s in ekern.states:
                        xn[idx[f"{s.name}_{new_j + 1}"]] = x[old_idx[f"{s.name}_{prev.edges.index(e) + 1}"]]
                x = xn
            cols = _columns(net, idx)
            g0, g1 = round(seg.t0 / GRID), round(seg.t1 / GRID)
            if g0 == 0:
                for key, bad in _errors(x[None, :], cols, v, znorm[seg.edges]).items():
                    if bad[0]:
                        last_bad[key] = 0.0
                    ever_bad[key] = bool(bad[0])
                _record(sig, cols, seg, x[None, :], np.array([0]), every, v, zs, stopped, stepper, p)
            chunk = hold if hold else 1000
            if isinstance(stepper, _NoisyRun):  # whole holds per call, as many as the memory bound allows
                piece = chunk * max(1, PIECE_VALUES // max(net.n, 1) // chunk)
            else:
                piece = _piece(chunk, net.n)  # grid states held at once: memory bounded in N
            gi = g0
            while gi < g1:
                k = min(piece, g1 - gi)
                X = stepper.advance(x, k, gi * GRID)
                grid_idx = np.arange(gi + 1, gi + k + 1)
                errs = _errors(X, cols, v, znorm[seg.edges])
                for key, bad in errs.items():
                    if bad.any():
                        last_bad[key] = grid_idx[np.nonzero(bad)[0][-1]] * GRID
                    ever_bad[key] = bool(bad[-1])
                _record(sig, cols, seg, X, grid_idx, every, v, zs, stopped, stepper, p)
                x = X[-1].copy()
                gi += k
                if bar is not None:
                    bar.update(k)
            if s_i + 1 < len(segs):  # the failed robot stops where it is
                if sc.failure is None:
                    raise ScenarioError(f"{sc.name}: {len(segs)} segments without a failure")
                k = sc.failure.robot - 1
                i = seg.robots.index(k)
                stopped = {
                    "q_x": x[idx[f"ref_x_{i + 1}"]] + x[idx[f"qbar_x_{i + 1}"]],
                    "q_y": x[idx[f"ref_y_{i + 1}"]] + x[idx[f"qbar_y_{i + 1}"]],
                    "phi": x[idx[f"phibar_{i + 1}"]] + v["phi_star"],
                    "robot": k,
                }
    finally:
        if bar is not None:
            bar.close()
    if x is None:
        raise ScenarioError(f"{sc.name}: no time segments to integrate")
    # met from the grid point after the last violation; None if violated at the end
    met_at = {k: (None if ever_bad[k] else float(round(last_bad[k] + GRID, 6))) for k in last_bad}
    # final errors over the robots and edges of the final network (a failed robot is out)
    final_error = {
        "heading": float(np.max(np.abs(x[cols["phibar"]]))),
        "velocity": float(np.max(np.abs(x[cols["pbar_f"]] / v["m"]))),
        "formation": float(np.max(np.hypot(x[cols["zbar_x"]], x[cols["zbar_y"]])))
        if len(cols["zbar_x"])
        else 0.0,
    }
    return Run(
        sc,
        np.arange(K) * sc.sample_dt,
        sig,
        met_at,
        final_error,
        float(np.max(sig["dHdt"])),  # every sample is set and finite (_record raises otherwise)
        time.perf_counter() - start,
        failed_robot=None if sc.failure is None else sc.failure.robot,
    )


def _columns(net: ph.Network, idx: Mapping[str, int]) -> dict[str, np.ndarray]:
    g = net.graph
    c = {}
    for key in ("qbar_x", "qbar_y", "phibar", "pbar_f", "pbar_phi", "ref_x", "ref_y"):
        c[key] = np.array([idx[f"{key}_{i + 1}"] for i in range(g.n_nodes)])
    for key in ("zbar_x", "zbar_y", "zd_x", "zd_y"):
        c[key] = np.array([idx[f"{key}_{j + 1}"] for j in range(g.n_edges)], dtype=int)
    return c


def _errors(X, cols, v, znorm) -> dict[str, np.ndarray]:
    """Per grid point: is any robot / edge outside 1 % of its target (conventions)?"""
    head = np.abs(X[:, cols["phibar"]]) > 0.01 * abs(v["phi_star"])
    vel = np.abs(X[:, cols["pbar_f"]] / v["m"]) > 0.01 * abs(v["v_star"])
    if len(cols["zbar_x"]):
        form = np.hypot(X[:, cols["zbar_x"]], X[:, cols["zbar_y"]]) > 0.01 * znorm
    else:
        form = np.zeros((X.shape[0], 1), dtype=bool)
    return {"heading": head.any(1), "velocity": vel.any(1), "formation": form.any(1)}


def _record(sig, cols, seg, X, grid_idx, every, v, zs, stopped, stepper, p) -> None:
    keep = grid_idx % every == 0
    if not keep.any():
        return
    Xs = X[keep]
    rows = grid_idx[keep] // every
    r, e = seg.robots, seg.edges
    sig["q_x"][np.ix_(rows, r)] = Xs[:, cols["ref_x"]] + Xs[:, cols["qbar_x"]]
    sig["q_y"][np.ix_(rows, r)] = Xs[:, cols["ref_y"]] + Xs[:, cols["qbar_y"]]
    sig["phi"][np.ix_(rows, r)] = Xs[:, cols["phibar"]] + v["phi_star"]
    sig["v_f"][np.ix_(rows, r)] = Xs[:, cols["pbar_f"]] / v["m"] + v["v_star"]
    sig["v_phi"][np.ix_(rows, r)] = Xs[:, cols["pbar_phi"]] / v["I_cm"]
    if e:
        sig["z_x"][np.ix_(rows, e)] = Xs[:, cols["zbar_x"]] + zs[e, 0]
        sig["z_y"][np.ix_(rows, e)] = Xs[:, cols["zbar_y"]] + zs[e, 1]
        sig["zd_x"][np.ix_(rows, e)] = Xs[:, cols["zd_x"]]
        sig["zd_y"][np.ix_(rows, e)] = Xs[:, cols["zd_y"]]
    if stopped:
        k = stopped["robot"]
        sig["q_x"][rows, k], sig["q_y"][rows, k], sig["phi"][rows, k] = (
            stopped["q_x"],
            stopped["q_y"],
            stopped["phi"],
        )
        sig["v_f"][rows, k] = sig["v_phi"][rows, k] = 0.0
    cas = stepper.cas
    K = Xs.shape[0]
    P = np.tile(p.reshape(-1, 1), (1, K))
    H = np.array(cas.H.map(K)(Xs.T, P)).ravel()
    U = stepper.inputs(grid_idx[keep]) if isinstance(stepper, _NoisyRun) else np.zeros((0, K))
    dH = np.array(cas.dHdt.map(K)(Xs.T, U, P)).ravel()
    sig["H"][rows] = H
    sig["dHdt"][rows] = dH
    bad = ~(np.isfinite(H) & np.isfinite(dH))
    if bad.any():  # a state that is finite but so large that the energy overflows: diverged
        i = int(np.argmax(bad))
        raise ph.IntegratorError(
            f"{stepper.sc.integrator}: the run diverged: H = {H[i]:.3g}, dH/dt = {dH[i]:.3g} "
            f"at t = {grid_idx[keep][i] * GRID:.6g} s"
        )


def _finite(v: float, path: str, flagged: list[str]) -> float | None:
    """``float(v)``, or None (with ``path`` added to ``flagged``) if it is NaN or infinite."""
    x = float(v)
    if math.isfinite(x):
        return x
    flagged.append(path)
    return None


def summary(run: Run) -> dict:
    """The ``summary.json`` document (schema in the README).

    Plain JSON only (``json.dumps(doc, allow_nan=False)`` succeeds): NaN in the per-robot
    and per-edge arrays means "not in the network" and is written as null; any other
    non-finite number is written as null and its path listed under ``non_finite`` (a key
    present only then). :func:`run_scenario` raises on a diverging run, so a run it returns
    has none."""
    sc = run.scenario
    flagged: list[str] = []
    samples = []
    for j, t in enumerate(sc.report_times):
        k = round(t / sc.sample_dt)
        if abs(k * sc.sample_dt - t) > 1e-9:
            k = int(np.argmin(np.abs(run.t - t)))
        row: dict[str, Any] = {"t": float(run.t[k])}
        for key in ("q_x", "q_y", "phi", "v_f", "v_phi", "z_x", "z_y", "zd_x", "zd_y"):
            row[key] = [
                None if np.isnan(val) else _finite(val, f"samples[{j}].{key}[{i}]", flagged)
                for i, val in enumerate(run.signals[key][k])
            ]
        row["H"] = _finite(run.signals["H"][k], f"samples[{j}].H", flagged)
        samples.append(row)
    from phsym.models.summary_schema import header  # schema version and units (models/schemas/)

    doc: dict[str, Any] = {
        **header(),
        "scenario": sc.name,
        "robots": sc.robots,
        "edges": len(sc.zstar),
        "samples": samples,
        "objectives": {
            k: {
                "met_at": run.met_at[k],
                "final_error": _finite(run.final_error[k], f"objectives.{k}.final_error", flagged),
            }
            for k in ("heading", "velocity", "formation")
        },
        "max_dHdt": _finite(run.max_dHdt, "max_dHdt", flagged),
    }
    if flagged:
        doc["non_finite"] = flagged
    json.dumps(doc, allow_nan=False)  # the guarantee above
    return doc
