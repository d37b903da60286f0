"""The checks and simulations of the candidate corrections (issue 18); ``phsym audit
--corrections`` writes the report (``docs/corrections.md``) and its figures.

Every status is computed here (nothing typed in): the checks reuse the audit's helpers
(:mod:`phsym.models.audit`) on the candidates' true loops and pH forms (:mod:`phsym.models.corrections`),
the objectives come from :func:`phsym.models.scenario.run_scenario`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import sympy as sp

import phsym as ph
from phsym.models import audit, corrections, paper
from phsym.models.audit import Finding, finding_block
from phsym.models.section_iv import table_values

__all__ = ["SCENARIOS", "check_candidates", "render", "run_corrections", "write_figures"]

SCENARIOS = ("line", "triangle", "line_noise", "triangle_noise", "ring_failure")
GRAPHS = (("line3", ph.line_incidence(3)), ("ring3", ph.ring_incidence(3)))
SIZES = range(2, 9)


def star_incidence(n: int) -> sp.ImmutableMatrix:
    """A star of ``n`` robots: edges 1 -> k (tail robot 1, head robot k), k = 2..n."""
    B = sp.zeros(n, n - 1)
    for j in range(n - 1):
        B[0, j], B[j + 1, j] = -1, 1
    return sp.ImmutableMatrix(B)


# ----------------------------------------------------------------------------- checks


def _passivity(truth, claim, graph: str) -> list[Finding]:
    f = truth.field_in(claim.states)
    d = ph.verify_dynamics(f, claim.states, claim.hamiltonian, truth.params)
    out = [
        Finding(
            "2c",
            "dH/dt",
            "along the true closed loop, dH/dt <= 0 with H of the candidate's pH form "
            "(all parameters symbolic)",
            f"graph={graph}",
            d.status,
            f"dH/dt > 0 at {audit._point(d.counterexample)}" if d.counterexample else (d.reason or "proved"),
        )
    ]
    vals = table_values()
    fv = f.xreplace(vals)
    Hv = claim.hamiltonian.xreplace(vals)
    cand = audit._drift_candidate(ph.incidence_matrix(_B(graph)), claim)
    dv = ph.verify_dynamics(fv, claim.states, Hv, (), candidates=[cand])
    ev = (
        f"dH/dt = {sp.N(fv.dot(claim.grad_H.xreplace(vals)).xreplace(dv.counterexample), 4)} > 0 at "
        f"{audit._point(dv.counterexample)}"
        if dv.counterexample
        else (dv.reason or "proved")
    )
    out.append(
        Finding(
            "2d",
            "dH/dt",
            "the same at the Section IV parameters (Table I, Section IV gains)",
            f"graph={graph}",
            dv.status,
            ev,
        )
    )
    return out


def _B(graph: str) -> sp.ImmutableMatrix:
    return dict(GRAPHS)[graph]


def _drift_identity(truth, claim, B, graph: str) -> Finding:
    """On {pbar = 0, w = 0} the true zbar' is the nominal front-end drift."""
    P = paper.params()
    S = {s.name: s for s in claim.states}
    N, M = B.shape
    sub = {s: 0 for s in claim.states if s.name.startswith("pbar")}
    for j in range(1, M + 1):
        sub[S[f"zd_x_{j}"]] = S[f"zbar_x_{j}"] / P["kd_x"]
        sub[S[f"zd_y_{j}"]] = S[f"zbar_y_{j}"] / P["kd_y"]
    f = truth.field_in(claim.states)
    pos = {s: k for k, s in enumerate(claim.states)}
    res = []
    for j in range(M):
        h, t = paper._ends(B, j)
        ph_h = S[f"phibar_{h + 1}"] + P["phi_star"]
        ph_t = S[f"phibar_{t + 1}"] + P["phi_star"]
        drift = P["v_star"] * sp.Matrix([sp.cos(ph_h) - sp.cos(ph_t), sp.sin(ph_h) - sp.sin(ph_t)])
        for ax, k in (("x", 0), ("y", 1)):
            res.append(f[pos[S[f"zbar_{ax}_{j + 1}"]]].xreplace(sub) - drift[k])
    st, msg = audit._zero_matrix(sp.Matrix(res))
    return Finding(
        "3a",
        "invariance",
        "on {pbar = 0, w = zbar - K^d z^d = 0} the true zbar_j' equals v_f* ((cos, sin)(phi_head) - "
        "(cos, sin)(phi_tail)); w = 0 invariant needs zbar' = 0, so all headings agree (connected graph, "
        "v_f* != 0, phibar in (-pi, pi))",
        f"graph={graph}",
        st,
        msg,
    )


def _reduction_identity(truth, claim, B, law: str, graph: str) -> Finding:
    """At a common heading theta, pbar' = -(s_i c.qbar_i + (B a)_i, k tanh theta + d (B b)_i)."""
    P = paper.params()
    S = {s.name: s for s in claim.states}
    N, M = B.shape
    th = sp.Symbol("theta", real=True)
    a = sp.symbols(f"a_1:{M + 1}", real=True)
    b = sp.symbols(f"b_1:{M + 1}", real=True)
    phi = th + P["phi_star"]
    c, cp = sp.Matrix([sp.cos(phi), sp.sin(phi)]), sp.Matrix([-sp.sin(phi), sp.cos(phi)])
    K = sp.diag(P["kf_x"], P["kf_y"])
    sub = {s: 0 for s in claim.states if s.name.startswith("pbar")}
    for i in range(1, N + 1):
        sub[S[f"phibar_{i}"]] = th
    for j in range(M):
        z = K.inv() * (a[j] * c + b[j] * cp)
        sub[S[f"zbar_x_{j + 1}"]], sub[S[f"zbar_y_{j + 1}"]] = z
        sub[S[f"zd_x_{j + 1}"]], sub[S[f"zd_y_{j + 1}"]] = z[0] / P["kd_x"], z[1] / P["kd_y"]
    f = truth.field_in(claim.states)
    pos = {s: k for k, s in enumerate(claim.states)}
    w = corrections.spring_weights(law, N)
    Ba, Bb = sp.Matrix(B) * sp.Matrix(a), sp.Matrix(B) * sp.Matrix(b)
    res = []
    for i in range(N):
        qb = sp.Matrix([S[f"qbar_x_{i + 1}"], S[f"qbar_y_{i + 1}"]])
        want = [-(w[i] * c.dot(qb) + Ba[i]), -(P["k_phi"] * sp.tanh(th) + P["d"] * Bb[i])]
        for k, name in enumerate((f"pbar_f_{i + 1}", f"pbar_phi_{i + 1}")):
            res.append(f[pos[S[name]]].xreplace(sub) - want[k])
    st, msg = audit._zero_matrix(sp.Matrix(res))
    return Finding(
        "3b",
        "reduction",
        "there, with a common heading theta and K^f zbar_j = a_j c + b_j c_perp (c = (cos, sin)(theta + "
        "phi*)), the true pbar_i' = -(s_i c.qbar_i + (B a)_i, k_phi tanh theta + d (B b)_i), s_i = 1 where "
        "the robot keeps the qbar spring",
        f"graph={graph}",
        st,
        msg,
    )


def _checked_graphs():
    """(family, N, incidence) of the lines, stars and rings whose graph steps are checked
    (``SIZES``; stars and rings from 3 nodes)."""
    for fam, make, least in (
        ("line", ph.line_incidence, 2),
        ("star", star_incidence, 3),
        ("ring", ph.ring_incidence, 3),
    ):
        for n in SIZES:
            if n >= least:
                yield fam, n, sp.Matrix(make(n))


def _linear_step(law: str) -> Finding:
    """pbar' = 0 at a common heading: B a + s.u = 0, t 1 + B b = 0 (+ ring: sum a = sum b = 0);
    the solutions must have a = b = 0 and t = 0 (t = k tanh theta / d)."""
    facts, bad = [], []
    for fam, n, B in _checked_graphs():
        N, M = B.shape
        s = corrections.spring_weights(law, N)
        # unknowns (a, b, t, u); rows: B a + diag(s) u = 0, t 1 + B b = 0, ring sums
        rows = [[*B.row(i), *([0] * M), 0, *[s[i] if k == i else 0 for k in range(N)]] for i in range(N)]
        rows += [[*([0] * M), *B.row(i), 1, *([0] * N)] for i in range(N)]
        if fam == "ring":
            rows.append([*([1] * M), *([0] * M), 0, *([0] * N)])
            rows.append([*([0] * M), *([1] * M), 0, *([0] * N)])
        A = sp.Matrix(rows)
        proj = [v[: 2 * M + 1, 0] for v in A.nullspace()]
        dim = sp.Matrix.hstack(*proj).rank() if proj else 0
        facts.append(f"{fam} N={n}: {dim}")
        if dim:
            bad.append(f"{fam} N={n}")
    status = ph.Status.REFUTED if bad else ph.Status.PROVED
    ev = "dimension of the family of solutions with a formation error or a heading error: " + ", ".join(facts)
    if bad:
        ev += (
            f"; nonzero for {', '.join(bad)}: along-track formation errors balanced by the qbar springs "
            "(the audit's T5 family)"
        )
    return Finding(
        "3c",
        "LaSalle set",
        "pbar' = 0 there has only the desired solution a = b = 0, theta = 0 (so zbar = 0): line, star and "
        f"ring graphs, checked for N = {SIZES.start}..{SIZES.stop - 1} (not a proof for every N)",
        "exact rational linear algebra",
        status,
        ev,
    )


def _t5_family(truth, claim, B, graph: str) -> Finding:
    pt = audit._equilibrium_with_formation_error(B, claim)
    sub = {**pt, paper.params()["phi_star"]: sp.pi / 2}
    res = truth.field_in(claim.states).xreplace(sub)
    st, msg = audit._zero_matrix(res)
    a = sorted({s for s in sp.Matrix(list(pt.values())).free_symbols if s.name.startswith("a_")}, key=str)
    status = {
        ph.Status.PROVED: ph.Status.REFUTED,
        ph.Status.REFUTED: ph.Status.PROVED,
    }.get(st, ph.Status.INCONCLUSIVE)
    ev = "the family is an equilibrium of this loop (" + msg + ")"
    if st is ph.Status.REFUTED:
        # the residual is linear in a: the family member with a = 0 is the only equilibrium iff full rank
        A = sp.Matrix(res).jacobian(a)
        linear = sp.expand(sp.Matrix(res) - A * sp.Matrix(a)) == sp.zeros(len(res), 1)
        full = linear and A.rank(simplify=True) == len(a)
        if not full:
            status = ph.Status.INCONCLUSIVE
        ev = (
            f"the family is not an equilibrium for any a != 0 (residual linear in a, rank {len(a)}): "
            if full
            else "the residual does not vanish identically, but some a != 0 may still be equilibria: "
        ) + msg
    return Finding(
        "3d",
        "audit T5",
        "the audit's equilibria with an along-track formation error (T5: zbar_y = a, qbar_y = -B k_f a) "
        "are not equilibria of this loop",
        f"graph={graph}, phi*=pi/2",
        status,
        ev,
    )


def _reference_consistency() -> Finding:
    """(a): d/dt (B^T q*) along (7) for two robots."""
    P = paper.params()
    phi = sp.symbols("phibar_1 phibar_2", real=True)
    dq = [P["v_star"] * sp.Matrix([sp.cos(p + P["phi_star"]), sp.sin(p + P["phi_star"])]) for p in phi]
    st, msg = audit._zero_matrix(dq[1] - dq[0])
    return Finding(
        "3e",
        "(7)",
        "the references stay in formation, d/dt (B^T q*) = 0 "
        "(edge 1 -> 2; q*' = v_f* (cos, sin)(phi) of (7))",
        "",
        st,
        msg + "; so B^T q*(0) = z* is lost as soon as the headings differ, and the loop is that of (24)",
    )


def check_candidates(
    graphs: tuple[str, ...] = ("line3", "ring3"),
) -> list[tuple[corrections.Candidate, list[Finding]]]:
    """Checks 1-3 of every candidate (symbolic, all parameters symbolic unless stated), the
    per-graph checks on ``graphs`` (the report uses both)."""
    out = []
    for cand in corrections.CANDIDATES.values():
        law = cand.law
        if cand is corrections.FRONT:
            out.append((cand, _front_checks(graphs)))
            continue
        findings: list[Finding] = []
        for graph, B in GRAPHS:
            if graph not in graphs:
                continue
            truth = corrections.corrected_truth(B, law)
            claim = corrections.corrected_claim(B, law)
            findings.append(
                audit._pattern_finding("1", "24", truth, graph, "every law uses only its allowed signals")
            )
            findings[-1] = Finding(
                "1",
                "pattern",
                "the law uses only own position and heading, own reference, neighbours' relative front-end "
                "positions and the edge states (no velocities)",
                f"graph={graph}",
                findings[-1].status,
                findings[-1].evidence,
            )
            v = ph.verify(claim)
            cert = ", ".join(sorted(v.certificate.methods())) if v.certificate else v.reason
            findings.append(
                Finding(
                    "2a",
                    "pH form",
                    "the candidate's pH form is a pH system (J skew, R >= 0)",
                    f"graph={graph}",
                    v.status,
                    f"certificate: {cert}",
                )
            )
            findings.append(
                audit._match_finding(
                    "2b",
                    "match",
                    "plant (6) + candidate law + extension (23) equals the candidate's pH form exactly",
                    f"graph={graph}",
                    truth,
                    claim,
                )
            )
            findings += _passivity(truth, claim, graph)
            findings.append(_drift_identity(truth, claim, B, graph))
            findings.append(_reduction_identity(truth, claim, B, law, graph))
            findings.append(_t5_family(truth, claim, B, graph))
        findings.append(_linear_step(law))
        if cand.references == "consistent":
            findings.append(_reference_consistency())
        out.append((cand, findings))
    return out


def _front_checks(graphs: tuple[str, ...] = ("line3", "ring3")) -> list[Finding]:
    """Checks 1-3 of candidate (d) (front-end velocity reference)."""
    import itertools

    import numpy as np

    P = paper.params()
    vp, delta, dphi = corrections._margin_symbols()
    cond = "d_phi = I_cm v_f*/d + m^2 v_f*^2/(4 d_f) + delta_phi, delta_phi > 0, v_f* > 0"
    out: list[Finding] = []
    for graph, B in GRAPHS:
        if graph not in graphs:
            continue
        truth = corrections.front_truth(B)
        claim = corrections.front_claim(B)
        tm = corrections.front_truth(B, margin=True)
        cm = corrections.front_claim(B, margin=True)
        f = truth.field_in(claim.states)
        fm = tm.field_in(cm.states)
        pat = audit._pattern_finding("1", "d", truth, graph, "every law uses only its allowed signals")
        out.append(
            Finding(
                "1",
                "pattern",
                "the law uses only own heading, neighbours' relative front-end positions and "
                "the edge states (no velocities, no own position, no reference)",
                f"graph={graph}",
                pat.status,
                pat.evidence,
            )
        )
        v = ph.verify(claim)
        out.append(
            Finding(
                "2e",
                "pH form",
                "the candidate's pH form is a pH system (J skew, R >= 0), no condition on the parameters",
                f"graph={graph}",
                v.status,
                v.reason or "proved",
            )
        )
        vm = ph.verify(cm)
        cert = ", ".join(sorted(vm.certificate.methods())) if vm.certificate else vm.reason
        out.append(
            Finding(
                "2a",
                "pH form",
                "the candidate's pH form is a pH system (J skew, R >= 0) with enough rotational friction",
                f"graph={graph}, {cond}",
                vm.status,
                f"certificate: {cert}",
            )
        )
        out.append(
            audit._match_finding(
                "2b",
                "match",
                "plant (6) + law (d) + extension (23) equals the candidate's pH form exactly (no condition)",
                f"graph={graph}",
                truth,
                claim,
            )
        )
        d = ph.verify_dynamics(fm, cm.states, cm.hamiltonian, tm.params, form=cm)
        out.append(
            Finding(
                "2c",
                "dH/dt",
                "along the true closed loop, dH/dt <= 0 (all parameters symbolic)",
                f"graph={graph}, {cond}",
                d.status,
                (d.certificate.method if d.certificate else d.reason) or "",
            )
        )
        # invariant set: p-bar = 0, w = 0, sin(phibar_i) = 0 (3a); there pbar' = -G (B K zbar)_i (3b)
        S = {s.name: s for s in claim.states}
        N, M = B.shape
        sub = {s: 0 for s in claim.states if s.name.startswith("pbar")}
        for j in range(1, M + 1):
            sub[S[f"zd_x_{j}"]] = S[f"zbar_x_{j}"] / P["kd_x"]
            sub[S[f"zd_y_{j}"]] = S[f"zbar_y_{j}"] / P["kd_y"]
        Kf = sp.diag(P["kf_x"], P["kf_y"])
        res = []
        for turns in itertools.product((0, 1), repeat=N):
            pt = {**sub, **{S[f"phibar_{i + 1}"]: sp.pi * turns[i] for i in range(N)}}
            fv = f.xreplace(pt)
            pos = {s: k for k, s in enumerate(claim.states)}
            for i in range(N):
                F = sp.zeros(2, 1)
                for j in range(M):
                    F += B[i, j] * Kf * sp.Matrix([S[f"zbar_x_{j + 1}"], S[f"zbar_y_{j + 1}"]])
                want = -paper.front_map(sp.pi * turns[i] + P["phi_star"]) * F
                res += [fv[pos[S[f"phibar_{i + 1}"]]]]
                res += [fv[pos[S[f"pbar_f_{i + 1}"]]] - want[0], fv[pos[S[f"pbar_phi_{i + 1}"]]] - want[1]]
        st, msg = audit._zero_matrix(sp.Matrix(res))
        out.append(
            Finding(
                "3b",
                "invariance",
                "on {pbar = 0, w = 0, phibar_i in {0, pi}} (3a) the true phibar_i' = 0 "
                "and pbar_i' = -G(phi_i) (B (x) I) K^f zbar: invariance needs (B (x) I) K^f zbar = 0 "
                "(G invertible)",
                f"graph={graph}, every phibar in {{0, pi}}^N",
                st,
                msg,
            )
        )
    # 3a: {dH/dt = 0} under the condition: R_pp > 0, R_phiphi > 0, extension block > 0
    node = corrections.front_node(1, margin=True)
    R = sp.Matrix(node.R)
    schur = R[2, 2] - R[1, 2] ** 2 / R[1, 1]
    lb = ph.prove.check_nonnegative(schur - delta, "Schur - delta >= 0", variables=node.states)
    pos_ok = all(bool(e.is_positive) for e in (R[0, 0], R[1, 1]))
    st = lb.status if pos_ok else ph.Status.INCONCLUSIVE
    out.append(
        Finding(
            "3a",
            "{dH/dt = 0}",
            "dH/dt = -grad H^T R grad H = 0 only where pbar = 0, sin(phibar_i) = 0 and "
            "w = 0: R_phiphi = v_f*/(d k_phi) > 0, the (pbar_f, pbar_phi) block is positive definite "
            "(pivot d_f > 0, Schur complement >= delta_phi > 0), the extension block (D^f K^d)^-1 > 0",
            cond,
            st,
            f"R_phiphi = {R[0, 0]}, pivot {R[1, 1]}; Schur complement - delta_phi >= 0: "
            f"{lb.certificate.method if lb.certificate else lb.reason}",
        )
    )
    # 3c: B y = 0 (ring: sum y = 0) only for y = 0
    facts, bad = [], []
    for fam, n, Bn in _checked_graphs():
        A = Bn if fam != "ring" else Bn.col_join(sp.ones(1, Bn.cols))
        dim = len(A.nullspace())
        facts.append(f"{fam} N={n}: {dim}")
        if dim:
            bad.append(f"{fam} N={n}")
    out.append(
        Finding(
            "3c",
            "LaSalle set",
            "B y = 0 (for a ring with sum_j y_j = 0, from sum z_j = 0 and sum z*_j = 0) "
            "only for y = 0, so zbar = 0: line, star and ring graphs, checked for "
            f"N = {SIZES.start}..{SIZES.stop - 1} (not a proof for every N)",
            "exact rational linear algebra",
            ph.Status.REFUTED if bad else ph.Status.PROVED,
            "dimension of the kernel: " + ", ".join(facts),
        )
    )
    # 3d: the invariant set also holds reversed robots (phibar = pi), unstable
    B = ph.line_incidence(3)
    truth = corrections.front_truth(B)
    claim = corrections.front_claim(B)
    f = truth.field_in(claim.states)
    pt = {s: sp.Integer(0) for s in claim.states}
    pt[claim.states[0]] = sp.pi
    st0, msg0 = audit._zero_matrix(f.xreplace(pt))
    vals = {**table_values(), vp: sp.Rational(1, 5)}
    vals.pop(P["v_star"], None)
    Jac = f.jacobian(claim.states).xreplace(pt).xreplace(vals)
    eig = np.linalg.eigvals(np.array(Jac.evalf(30), dtype=float))
    re = float(np.max(eig.real))
    out.append(
        Finding(
            "3d",
            "LaSalle set",
            "the largest invariant set holds only the desired formation (phibar = 0)",
            "graph=line3",
            ph.Status.REFUTED if st0 is ph.Status.PROVED else ph.Status.INCONCLUSIVE,
            f"robot 1 reversed (phibar_1 = pi: it drives backwards, its front end moves with the others), "
            f"pbar = 0, zbar = 0, z^d = 0 is an equilibrium of the true loop ({msg0}); it is unstable: the "
            f"Jacobian there has an eigenvalue with real part {re:.4g} > 0 at the Section IV parameters. "
            "No continuous law makes one heading globally attractive on the circle (Bhat and Bernstein, "
            "Systems & Control Letters 39, 2000): some initial states must fail to converge to it; law "
            "(24) avoids this only by treating phibar as a real number",
        )
    )
    # 2d: the Section IV parameters satisfy the condition (exact arithmetic)
    tv = table_values()
    margin = (
        P["d_phi"] - P["I_cm"] * P["v_star"] / P["d"] - P["m"] ** 2 * P["v_star"] ** 2 / (4 * P["d_f"])
    ).xreplace(tv)
    out.append(
        Finding(
            "2d",
            "dH/dt",
            "the Section IV parameters (Table I, v_f* = 0.2) satisfy the condition of 2c",
            "exact rational arithmetic",
            ph.Status.PROVED if margin > 0 else ph.Status.REFUTED,
            f"d_phi - I_cm v_f*/d - m^2 v_f*^2/(4 d_f) = {margin} = {float(margin):.6g}",
        )
    )
    order = {"1": 0, "2a": 1, "2b": 2, "2c": 3, "2d": 4, "2e": 5, "3a": 6, "3b": 7, "3c": 8, "3d": 9}
    return sorted(out, key=lambda f: (order[f.id], f.variant))


# ----------------------------------------------------------------------------- simulations


@dataclass(frozen=True)
class Objectives:
    """One simulated scenario: met-at times and final errors (conventions, 1 %, 1 ms grid)."""

    law: str
    scenario: str
    met_at: dict
    final_error: dict
    max_dHdt: float


TUNED = ("kf_x=10",)
"""A larger lateral spring gain (x is across the track for phi* = pi/2) for candidate (d)."""
LONG = "t_final=300"
"""A longer horizon for candidate (d) at the Section IV gains."""


def simulate_all(laws=("24", *corrections.LAWS)) -> dict[tuple[str, str], object]:
    """Every scenario of :data:`SCENARIOS` under every law (the runs, keyed (law, scenario)),
    and candidate (d) on the line and the triangle with :data:`TUNED` (keyed
    ``("corrected_d", "line, kf_x=10")``)."""
    from phsym.models.scenario import load_scenario, run_scenario

    runs: dict[tuple[str, str], object] = {
        (law, name): run_scenario(load_scenario(name, [f'law="{law}"'])) for law in laws for name in SCENARIOS
    }
    for name in ("line", "triangle", "ring_failure"):
        runs[("corrected_d", f"{name}, {', '.join(TUNED)}")] = run_scenario(
            load_scenario(name, ["law=corrected_d", *TUNED])
        )
    for name in ("line", "ring_failure"):
        runs[("corrected_d", f"{name}, {LONG}")] = run_scenario(
            load_scenario(name, ["law=corrected_d", LONG, "report_times=[0, 60, 300]"])
        )
    return runs


def run_corrections(simulate: bool = True) -> dict:
    """Checks and (optionally) simulations: ``{"checks": ..., "runs": ...}``."""
    return {"checks": check_candidates(), "runs": simulate_all() if simulate else {}}


def write_figures(runs: dict, directory: Path) -> list[Path]:
    """Per candidate: the line and triangle signals and the ring-failure trajectories."""
    from phsym.models import figures

    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for law in corrections.LAWS:
        for name in ("line", "triangle"):
            p = directory / f"corrections_{law}_{name}.png"
            figures.plot_signals(runs[(law, name)], p)
            written.append(p)
        p = directory / f"corrections_{law}_ring_failure.png"
        figures.plot_trajectories([runs[(law, "ring_failure")]], p)
        written.append(p)
    return written


# ----------------------------------------------------------------------------- report


def _verdicts(findings: list[Finding]) -> dict[str, ph.Status]:
    groups = {"1": ("1",), "2": ("2a", "2b", "2c", "2d"), "3": ("3a", "3b", "3c", "3d", "3e")}
    return {g: ph.Status.combine([f.status for f in findings if f.id in ids]) for g, ids in groups.items()}


def _met(v) -> str:
    return "never" if v is None else f"{v:.3f} s"


def check_rows(checks) -> list[str]:
    """One table row per candidate and check."""
    return [
        f"| {cand.law} | {f.id} | {f.claim} | {f.variant} | **{f.status.value.upper()}** |"
        for cand, findings in checks
        for f in findings
    ]


def render_checks(checks) -> str:
    """The checks section (what the fast test compares with the document)."""
    lines = [
        "## Checks 1-3 (symbolic)",
        "",
        "| candidate | check | claim | variant | status |",
        "|---|---|---|---|---|",
    ]
    lines += check_rows(checks)
    for cand, findings in checks:
        lines += ["", f'### {cand.title} (`law = "{cand.law}"`)', ""]
        for f in findings:
            lines += finding_block(f, "####")
    return "\n".join(lines).rstrip() + "\n"


def _all_met(run) -> bool:
    return all(v is not None for v in run.met_at.values())


def render(result: dict) -> str:
    """The report as markdown (deterministic: no dates, no timings)."""
    checks, runs = result["checks"], result["runs"]
    lines = [
        "# Candidate corrections of the formation law (issue 18)",
        "",
        "Generated by `phsym audit --corrections` from `models/corrections.py` and",
        "`models/corrections_report.py`; do not edit by hand (`tests/test_corrections.py` fails when this",
        "file is out of date). Statuses are phsym's three outcomes. Checks: 1 the information pattern;",
        "2 the exact closed loop (plant (6) + law + controller states) matched against the candidate's pH",
        "form, and dH/dt <= 0 along the *true* loop; 3 the largest invariant set in {dH/dt = 0} (LaSalle);",
        "4 cost and the ring failure. The true loops are those the scenarios simulate",
        "(`phsym simulate triangle --set law=corrected_d` reproduces a run).",
        "",
        "## Result",
        "",
        "| candidate | 1 pattern | 2 pH match, dH/dt <= 0 | 3 invariant set = desired formation | cost (4) |",
        "|---|---|---|---|---|",
    ]
    for cand, findings in checks:
        v = _verdicts(findings)
        c2 = f"**{v['2'].value.upper()}**"
        if v["2"] is ph.Status.PROVED and any(f.id == "2e" for f in findings):
            c2 += " if d_phi >= I_cm v_f*/d + m^2 v_f*^2/(4 d_f) and v_f* > 0 (2c); refuted without (2e)"
        c3 = f"**{v['3'].value.upper()}**"
        if v["3"] is ph.Status.PROVED and v["2"] is not ph.Status.PROVED:
            c3 += (
                " for the equilibria on {pbar = 0, w = 0} (graph step checked for N = 2..8); not a "
                "convergence proof (2 fails)"
            )
        bad3 = [f.id for f in findings if f.id.startswith("3") and f.status is not ph.Status.PROVED]
        if v["3"] is ph.Status.REFUTED and set(bad3) == {"3d"}:
            c3 += " only by unstable reversed robots (3d); 3a-3c proved (graph step checked for N = 2..8)"
        lines.append(f"| {cand.title} | **{v['1'].value.upper()}** | {c2} | {c3} | {cand.cost} |")
    lines += [
        "",
        "**(a), (b), (c) fail check 2, all for the same reason.** The rows zbar_j' of the true loop are",
        "a kinematic identity of the plant (zbar_j' = r_head' - r_tail'), which no law changes. With",
        "pbar = p - M^r (v_f*, 0) they are the pH form's G*^T dH/dpbar *plus* the nominal front-end drift",
        "v_f* ((cos, sin)(phi_head) - (cos, sin)(phi_tail)) (rows 2b, 3a): the front ends of robots with",
        "different headings drift apart at the reference speed. That term does not pass through the input,",
        "is not a function of what the robots measure, and makes dH/dt > 0 where the headings differ and",
        "nothing dissipates (rows 2c, 2d). So LaSalle is not available for (a)-(c); their rows 3 are",
        "statements about the equilibria of the true loop on {pbar = 0, w = 0}. There, (a) keeps the",
        "audit's T5 family (it is law (24); its reference consistency is lost as soon as the headings",
        "differ, row 3e), while (b) and (c) remove it (rows 3c, 3d).",
        "",
        "**(d) removes the drift instead of fighting it**: each robot tracks the body velocity",
        "v*(phi) = G(phi)^-T (cos, sin)(phi*) v_f* that moves its *front end* with the common velocity,",
        "whatever its heading (v*(phi) = (v_f* cos phibar, -(v_f*/d) sin phibar): the steering is part of",
        "the reference). v*(phi) depends on the heading only, so the law needs no velocity. Its true",
        "loop matches its pH form exactly for all parameters (2b), and the form is passive, so dH/dt <= 0",
        "along the true loop, when the rotational friction covers the gyroscopic term of the heading-",
        "dependent reference: d_phi >= I_cm v_f*/d + m^2 v_f*^2/(4 d_f), v_f* > 0 (2a, 2c; without the",
        "condition the form is refuted, 2e; Table I satisfies it, 2d).",
        "LaSalle then gives pbar = 0, w = 0, zbar = 0 and sin(phibar_i) = 0 (3a-3c; the graph step checked",
        "for N = 2..8). Check 3 as asked is REFUTED only by robots reversed by pi (3d): unstable",
        "equilibria; no continuous law makes one heading attractive from every heading on the circle.",
    ]
    if runs:
        met = [law for law in corrections.LAWS if all(_all_met(runs[(law, n)]) for n in ("line", "triangle"))]
        tuned = ", ".join(TUNED)
        tm = {
            n: "met" if _all_met(runs[("corrected_d", f"{n}, {tuned}")]) else "not met"
            for n in ("line", "triangle", "ring_failure")
        }
        long_met = _met(runs[("corrected_d", f"line, {LONG}")].met_at["formation"])
        lines += [
            "",
            "In simulation (below), all three objectives are met on the Section IV line and triangle",
            f"(noise-free, Section IV gains, 60 s) by: {', '.join(met) if met else 'none'}. "
            "Candidate (d) at the Section IV gains meets them on the triangle but converges slowly across",
            f"the track on the line (formation met at {long_met} in a 300 s run):",
            "the lateral spring force has to turn the robot against the rotational friction d_phi. With the",
            f"lateral gain {tuned} (the proofs hold for every positive gain): line {tm['line']},",
            f"triangle {tm['triangle']}, ring failure {tm['ring_failure']}. Candidate (a) meets",
            "the 1 % objective but not exactly (final formation error on the line",
            f"{runs[('corrected_a', 'line')].final_error['formation']:.3g} m, of a 0.004 m tolerance): its",
            "references drift apart while the headings differ. With 1 mm noise the velocity error sits at",
            'the 1 % threshold (2 mm/s) for every law, so its "met at" is near the end of the run or never.',
            "",
            "## Objectives (conventions: 1 %, met-at on the 1 ms grid; law 24 for comparison)",
            "",
        ]
        labels = [*SCENARIOS, f"line, {tuned}", f"triangle, {tuned}", f"ring_failure, {tuned}"]
        labels += [f"line, {LONG}", f"ring_failure, {LONG}"]
        for name in labels:
            lines += [
                f"### {name}",
                "",
                "| law | heading met at | velocity met at | formation met at | final heading error [rad] | "
                "final velocity error [m/s] | final formation error [m] | max dH/dt [W] |",
                "|---|---|---|---|---|---|---|---|",
            ]
            for law in ("24", *corrections.LAWS):
                if (law, name) not in runs:
                    continue
                r = runs[(law, name)]
                fe = r.final_error
                lines.append(
                    f"| {law} | {_met(r.met_at['heading'])} | {_met(r.met_at['velocity'])} | "
                    f"{_met(r.met_at['formation'])} | {fe['heading']:.3g} | {fe['velocity']:.3g} | "
                    f"{fe['formation']:.3g} | {r.max_dHdt:.3g} |"
                )
            lines.append("")
        lines += [
            "max dH/dt is the largest sampled dH/dt of the monitored H of the candidate (for 24: H of (25));",
            "with noise the measured positions differ from the true ones, so H is not a storage function of",
            "the noisy loop.",
            "",
            "## Cost and the ring failure (4)",
            "",
            "| candidate | extra knowledge or communication | ring failure (ring of 6, robot 4 stops at "
            "20 s) |",
            "|---|---|---|",
        ]
        for cand, _ in checks:
            r = runs[(cand.law, "ring_failure")]
            ok = "all objectives met" if _all_met(r) else "not all objectives met by 60 s"
            lines.append(
                f"| {cand.law} | {cand.cost} | {ok} (formation {_met(r.met_at['formation'])}, "
                f"final formation error {r.final_error['formation']:.3g} m) |"
            )
        lines += ["", "## Figures", ""]
        for law in corrections.LAWS:
            lines.append(
                f"- `{law}`: ![line](figures/corrections_{law}_line.png) "
                f"![triangle](figures/corrections_{law}_triangle.png) "
                f"![ring failure](figures/corrections_{law}_ring_failure.png)"
            )
        lines.append("")
    lines += ["", render_checks(checks)]
    return "\n".join(lines).rstrip() + "\n"
