"""The audit of the paper's claims: every statement phsym can check, for the printed variants
and the conventions' defaults. ``phsym audit`` writes the report (``docs/audit.md``).

Each finding is computed here; nothing in the report is typed in. Statuses are phsym's three
outcomes: PROVED (with the method), REFUTED (with the exact residual or a counterexample),
INCONCLUSIVE (with the reason).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import sympy as sp

import phsym as ph
from phsym.models import paper
from phsym.models.section_iv import table_values

__all__ = ["Finding", "render", "run_audit"]


@dataclass(frozen=True)
class Finding:
    """One checked claim."""

    id: str
    ref: str
    claim: str
    variant: str
    status: ph.Status
    evidence: str


def _fmt(e, limit: int = 600) -> str:
    s = str(e)
    return s if len(s) <= limit else s[: limit - 20] + f" ... ({len(s)} chars)"


def _rows(states, residual) -> str:
    items = [
        f"`{s}`: `{_fmt(sp.factor_terms(e), 300)}`" for s, e in zip(states, residual, strict=True) if e != 0
    ]
    return "; ".join(items) if items else "all rows 0"


def _zero(expr) -> tuple[ph.Status, str]:
    """Three-outcome identity check of ``expr == 0``."""
    e = sp.sympify(expr)
    rng = np.random.default_rng(7)
    z = ph._sym.is_zero(e, rng)
    if z is True:
        return ph.Status.PROVED, "simplifies to 0"
    if z is False:
        shown = sp.factor_terms(sp.expand(e))
        if sp.count_ops(shown) < 200:  # display only: short residuals are worth tidying
            shown = min((shown, sp.factor_terms(sp.trigsimp(shown))), key=sp.count_ops)
        return ph.Status.REFUTED, f"residual `{_fmt(shown, 400)}`"
    return ph.Status.INCONCLUSIVE, f"residual `{_fmt(e, 200)}` not simplified, nonzero nowhere sampled"


def _zero_matrix(M) -> tuple[ph.Status, str]:
    results = [_zero(e) for e in sp.Matrix(M)]
    status = ph.Status.combine([s for s, _ in results])
    bad = [f"[{k}] {msg}" for k, (s, msg) in enumerate(results) if s is not ph.Status.PROVED]
    return status, ("all entries simplify to 0" if not bad else "; ".join(bad))


def _point(p) -> str:
    return ", ".join(f"{k}={v:.4g}" for k, v in sorted(p.items(), key=lambda kv: kv[0].name))


# ----------------------------------------------------------------------------- the findings


def _reduction() -> list[Finding]:
    out = []
    Pp = paper.params()
    for friction in paper.FRICTIONS:
        red = paper.wheeled_robot(friction)
        sys = red.system
        qx, qy, phi, pf, pphi = sys.states
        S = sp.Matrix([[sp.cos(phi), 0], [sp.sin(phi), 0], [0, 1]])
        Dr = paper.friction_matrix(friction, phi)
        printed_J = sp.BlockMatrix([[sp.zeros(3), S], [-S.T, sp.zeros(2)]]).as_explicit()
        checks = [
            sp.Matrix(sys.J) - printed_J,
            sp.Matrix(sys.R) - sp.diag(sp.zeros(3), Dr),
            sp.Matrix([sys.hamiltonian - (pf**2 / Pp["m"] + pphi**2 / Pp["I_cm"]) / 2]),
            sys.ports["u"].g - sp.Matrix.vstack(sp.zeros(3, 2), sp.eye(2)),
        ]
        st, msg = _zero_matrix(sp.Matrix.vstack(*[sp.Matrix(c).reshape(c.rows * c.cols, 1) for c in checks]))
        out.append(
            Finding(
                "R1",
                "(1)-(6)",
                "the reduction of (1) by the constraint (3) is the printed (6) with D^r = S^T D^rb S",
                f"friction={friction}",
                st,
                f"computed S = {_fmt(red.S.tolist())}, M^r = {_fmt(red.reduced_mass.tolist())}, "
                f"bracket block {_fmt(red.bracket.tolist())}, "
                f"D^r = {_fmt(sp.Matrix(sys.R)[3:, 3:].tolist())}; "
                f"comparison with (6): {msg}",
            )
        )
    red = paper.wheeled_robot()
    phi, pf, pphi = red.system.states[2:]
    vf, vphi = pf / paper.params()["m"], pphi / paper.params()["I_cm"]
    lateral = sp.Matrix([-sp.sin(phi), sp.cos(phi), 0]) * paper.params()["m"] * vf * vphi
    st, msg = _zero_matrix(red.constraint_force - lateral)
    out.append(
        Finding(
            "R2",
            "(3)",
            "the force the reduction drops is the lateral centripetal force m v_f v_phi (-sin, cos)",
            "friction=physical",
            st,
            f"A lambda = {_fmt(red.constraint_force.T)}; {msg}",
        )
    )
    return out


def _proposition1() -> list[Finding]:
    out = []
    for friction in paper.FRICTIONS:
        claim = paper.heading_velocity_claim(friction)
        v = ph.verify(claim)
        out.append(
            Finding(
                "P1",
                "(15)",
                "the closed loop (15) is a pH system (J skew, R >= 0)",
                f"friction={friction}",
                v.status,
                f"certificate: {', '.join(sorted(v.certificate.methods())) if v.certificate else v.reason}",
            )
        )
        for ff in paper.FEEDFORWARDS:
            truth = paper.heading_velocity_truth(friction, feedforward=ff)
            m = ph.verify_match(truth.field, claim, extra_params=truth.params)
            res = ph.match(truth.field, claim, truth.params)
            out.append(
                Finding(
                    "P2",
                    "(12)-(15)",
                    "plant (6) + law (12) equals the pH form (15) exactly",
                    f"friction={friction}, feedforward={ff}",
                    m.status,
                    _rows(claim.states, res),
                )
            )
            d = ph.verify_dynamics(truth.field, truth.states, claim.hamiltonian, truth.params)
            if d.status is ph.Status.PROVED:
                ev = f"dH/dt = `{_fmt(d.dHdt)}`; proof: {d.proof.method}"
            elif d.status is ph.Status.REFUTED:
                ev = f"dH/dt > 0 at {_point(d.counterexample)}"
            else:
                if d.reason is None:
                    raise ValueError(f"verify_dynamics: {d.status.value} without a reason")
                ev = d.reason
            out.append(
                Finding(
                    "P3",
                    "(17)",
                    "along the true closed loop, dH^hv/dt <= 0",
                    f"friction={friction}, feedforward={ff}",
                    d.status,
                    ev,
                )
            )
            if ff == "compensate":
                qb, pb = claim.states[:3], claim.states[3:]
                Mi = sp.diag(paper.params()["m"], paper.params()["I_cm"]).inv()
                Dr = paper.friction_matrix(friction, qb[2] + paper.params()["phi_star"])
                printed = -(sp.Matrix(pb).T * Mi * Dr * Mi * sp.Matrix(pb))[0, 0]
                st, msg = _zero(d.dHdt - printed)
                out.append(
                    Finding(
                        "P4",
                        "(17)",
                        "dH^hv/dt equals the printed -pbar^T M^-1 D^r M^-1 pbar",
                        f"friction={friction}, feedforward={ff}",
                        st,
                        msg,
                    )
                )
    claim = paper.heading_velocity_claim()
    lb = ph.prove.check_nonnegative(claim.hamiltonian, "H^hv >= 0", variables=claim.states)
    h0 = claim.hamiltonian.xreplace({s: 0 for s in claim.states})
    out.append(
        Finding(
            "P5",
            "(16)",
            "H^hv(0) = 0 and H^hv >= 0",
            "potential=logcosh",
            ph.Status.combine([lb.status, _zero(h0)[0]]),
            f"H(0) = {h0}; H >= 0: {lb.certificate.method if lb.certificate else lb.reason} "
            "(strict positivity away from 0 not attempted)",
        )
    )
    qb = claim.states[:3]
    phi = qb[2] + paper.params()["phi_star"]
    S = sp.Matrix([[sp.cos(phi), 0], [sp.sin(phi), 0], [0, 1]])
    lhs = S.T * sp.Matrix([sp.diff(claim.hamiltonian, s) for s in qb])
    rhs = sp.Matrix([qb[0] * sp.cos(phi) + qb[1] * sp.sin(phi), paper.params()["k_phi"] * sp.tanh(qb[2])])
    st, msg = _zero_matrix(lhs - rhs)
    out.append(
        Finding(
            "P6", "(18)", "S^T dH/dqbar = (qbar_x cos phi + qbar_y sin phi, k_phi tanh phibar)", "", st, msg
        )
    )
    # equilibria of (15): pbar = 0, phibar = 0, qbar_x cos phi* + qbar_y sin phi* = 0
    f = claim.dynamics
    t = sp.Symbol("t", real=True)
    eq = {
        claim.states[3]: 0,
        claim.states[4]: 0,
        claim.states[2]: 0,
        qb[0]: -t * sp.sin(paper.params()["phi_star"]),
        qb[1]: t * sp.cos(paper.params()["phi_star"]),
    }
    st, msg = _zero_matrix(f.xreplace(eq))
    out.append(
        Finding(
            "P7",
            "Prop. 1, Remark 1",
            "the equilibria of (15) are pbar = 0, phibar = 0 and the line "
            "qbar_x cos phi* + qbar_y sin phi* = 0 (qbar is not driven to 0)",
            "",
            st,
            f"the field vanishes on the line qbar = t(-sin phi*, cos phi*): {msg}; off it, pbar' = 0 needs "
            "(18) = 0, i.e. tanh phibar = 0 and qbar_x cos phi + qbar_y sin phi = 0",
        )
    )
    return out


def _pattern_finding(fid: str, law: str, truth: paper.Loop, graph: str, ok_text: str) -> Finding:
    """Whether each robot's law uses only the signals of the paper's information pattern."""
    viol = ph.information_violations(truth.laws, truth.signals, truth.params, truth.velocity_signals)
    return Finding(
        fid,
        f"({law})",
        f"law ({law}) uses only positions, headings and neighbours' relative positions",
        f"graph={graph}",
        ph.Status.REFUTED if viol else ph.Status.PROVED,
        "; ".join(viol) if viol else ok_text,
    )


def _match_finding(
    fid: str, ref: str, text: str, variant: str, truth: paper.Loop, claim, prefix: str = ""
) -> Finding:
    """Exact match of the true field against a claimed pH form, with the residual rows."""
    f = truth.field_in(claim.states)
    status = ph.verify_match(f, claim, extra_params=truth.params).status
    rows = _rows(claim.states, ph.match(f, claim, truth.params))
    return Finding(fid, ref, text, variant, status, prefix + rows)


def _formation(B, graph: str) -> list[Finding]:
    out = []
    Pp = paper.params()
    # (20): printed compact law vs u^hv + u^f
    truth20 = paper.formation_truth(B, "20")
    k = 1
    law = truth20.laws[k]
    phim = sp.Symbol("meas_phi_1", real=True)
    Dr = paper.friction_matrix("physical", phim)
    G = paper.front_map(phim)
    Kf, Df = sp.diag(Pp["kf_x"], Pp["kf_y"]), sp.diag(Pp["df_x"], Pp["df_y"])
    printed = -sp.Matrix([0, Pp["k_phi"] * sp.tan(phim - Pp["phi_star"])]) - Dr * sp.Matrix([Pp["v_star"], 0])
    for j in range(B.cols):
        if B[0, j] != 0:
            zb = sp.Matrix(sp.symbols(f"meas_zbar_x_{j + 1} meas_zbar_y_{j + 1}", real=True))
            zd = sp.Matrix(sp.symbols(f"meas_zdot_x_{j + 1} meas_zdot_y_{j + 1}", real=True))
            printed -= B[0, j] * G * (Kf * zb + Df * zd)
    st, msg = _zero_matrix(law - printed)
    out.append(
        Finding(
            "F1",
            "(20)",
            "the printed compact law (20) equals u^hv (12) + u^f (19) of robot 1",
            f"graph={graph}",
            st,
            msg,
        )
    )
    out.append(_pattern_finding("F2", "20", truth20, graph, "every law uses only its allowed signals"))
    claim20 = paper.formation_claim(B, "20")
    out.append(
        _match_finding(
            "F3",
            "(20) closed loop",
            "plant + law (20) equals the printed pH closed loop with D-bar",
            f"graph={graph}",
            truth20,
            claim20,
        )
    )
    # (24) and (26)
    truth = paper.formation_truth(B, "24")
    out.append(
        _pattern_finding("F4", "24", truth, graph, "every law uses only its allowed signals (no velocities)")
    )
    claim = paper.formation_claim(B, "24")
    f = truth.field_in(claim.states)
    v = ph.verify(claim)
    out.append(
        Finding(
            "F5",
            "(26)",
            "(26) is a pH system (so dH/dt <= 0 along (26))",
            f"graph={graph}",
            v.status,
            f"certificate: {', '.join(sorted(v.certificate.methods())) if v.certificate else v.reason}",
        )
    )
    out.append(
        _match_finding(
            "F6",
            "(24)-(26)",
            "plant + law (24) + extension (23) equals the pH form (26) exactly",
            f"graph={graph}",
            truth,
            claim,
        )
    )
    # (27) vs dH/dt of (26)
    gH = claim.grad_H
    dHdt = -(gH.T * claim.R * gH)[0, 0]
    N, M = B.shape
    pb = sp.Matrix([s for s in claim.states if s.name.startswith("pbar")])
    Mi = sp.kronecker_product(sp.eye(N), sp.diag(Pp["m"], Pp["I_cm"]).inv())
    Drr = sp.kronecker_product(sp.eye(N), sp.diag(Pp["d_f"], Pp["d_phi"]))
    w = sp.Matrix([])
    Kc = sp.kronecker_product(sp.eye(M), sp.diag(Pp["kc_x"], Pp["kc_y"]))
    Kd = sp.kronecker_product(sp.eye(M), sp.diag(Pp["kd_x"], Pp["kd_y"]))
    zb = sp.Matrix([s for s in claim.states if s.name.startswith("zbar")])
    zd = sp.Matrix([s for s in claim.states if s.name.startswith("zd")])
    w = zb - Kd * zd
    printed27 = -(pb.T * Mi * Drr * Mi * pb)[0, 0] - (w.T * Kc * w)[0, 0]
    st, msg = _zero(dHdt - printed27)
    out.append(
        Finding(
            "F7",
            "(27)",
            "dH/dt along (26) equals the printed (27)",
            f"graph={graph}",
            st,
            msg.replace("residual", "dH/dt(26) - (27) ="),
        )
    )
    d = ph.verify_dynamics(f, claim.states, claim.hamiltonian, truth.params)
    out.append(
        Finding(
            "F8",
            "(25), (27)",
            "along the true closed loop of (24), dH/dt <= 0 with H of (25)",
            f"graph={graph}",
            d.status,
            f"dH/dt > 0 at {_point(d.counterexample)}" if d.counterexample else (d.reason or ""),
        )
    )
    # the same at the paper's Section IV parameters (Table I, gains of Section IV)
    vals = table_values()
    fv = f.xreplace(vals)
    dv = ph.verify_dynamics(
        fv, claim.states, claim.hamiltonian.xreplace(vals), (), candidates=[_drift_candidate(B, claim)]
    )
    out.append(
        Finding(
            "F9",
            "(25), (27)",
            "along the true closed loop of (24), dH/dt <= 0, at the Section IV parameters",
            f"graph={graph}, Table I and Section IV gains",
            dv.status,
            f"dH/dt = {sp.N(fv.dot(claim.grad_H.xreplace(vals)).xreplace(dv.counterexample), 4)} > 0 at "
            f"{_point(dv.counterexample)}"
            if dv.counterexample
            else (dv.reason or ""),
        )
    )
    # corrected form
    corr = paper.formation_claim(B, "24_corrected")
    vc = ph.verify(corr)
    out.append(
        Finding(
            "C1",
            "corrected (26)",
            "H' = H^hv + H^f + 1/2 w^T D^f K^c w, R' = blkdiag(0, D^r, 0, "
            "(D^f K^d)^-1), no virtual damper, is a pH system",
            f"graph={graph}",
            vc.status,
            f"certificate: {', '.join(sorted(vc.certificate.methods())) if vc.certificate else vc.reason}",
        )
    )
    out.append(
        _match_finding(
            "C2",
            "corrected (26)",
            "plant + law (24) equals the corrected pH form",
            f"graph={graph}, zbar of front ends (as in the paper)",
            truth,
            corr,
            prefix="remaining residual (nominal front-end motion): ",
        )
    )
    tref = paper.formation_truth(B, "24", relative_to="references")
    c3 = _match_finding(
        "C3",
        "corrected (26)",
        "with zbar measured relative to the robots' reference points, "
        "plant + law (24) equals the corrected pH form exactly",
        f"graph={graph}, zbar relative to q*",
        tref,
        corr,
    )
    viol = ph.information_violations(tref.laws, tref.signals, tref.params, tref.velocity_signals)
    out.append(
        replace(c3, evidence=f"{c3.evidence}; but the information pattern then fails: {'; '.join(viol)}")
    )
    # Theorem 1: an equilibrium with zbar != 0 in {dH/dt = 0}
    pt = _equilibrium_with_formation_error(B, claim)
    sub = dict(pt)
    sub[Pp["phi_star"]] = sp.pi / 2
    zeros = [s for s in claim.inputs]
    st_t, msg_t = _zero_matrix(f.xreplace(sub))
    st_c, msg_c = _zero_matrix(claim.dynamics.xreplace(sub).xreplace({u: 0 for u in zeros}))
    zbar = {s: v for s, v in pt.items() if s.name.startswith("zbar") and v != 0}
    ok = st_t is ph.Status.PROVED and st_c is ph.Status.PROVED
    out.append(
        Finding(
            "T5",
            "Thm. 1, (28)-(36)",
            "on the set where dH/dt = 0 the formation error vanishes (zbar -> 0)",
            f"graph={graph}, phi*=pi/2",
            ph.Status.REFUTED if ok else ph.Status.INCONCLUSIVE,
            f"for all real a_j, the points pbar = 0, phibar = 0, zbar = {zbar}, z^d = (K^d)^-1 zbar, "
            f"qbar_y = -(B kf_y zbar_y) are equilibria of the true loop ({msg_t}) and of (26) ({msg_c}), "
            "with dH/dt = 0 there but zbar != 0: the qbar-spring of (9) balances the along-track spring "
            "forces; the printed (30) drops the qbar terms. At these equilibria phi = phi* and v_f = v_f*; "
            "only the along-track formation objective fails",
        )
    )
    # the same family for the closed loop of (20)
    pt20 = _equilibrium_with_formation_error(B, claim20)
    sub20 = {**pt20, Pp["phi_star"]: sp.pi / 2}
    st_t, msg_t = _zero_matrix(truth20.field_in(claim20.states).xreplace(sub20))
    st_c, msg_c = _zero_matrix(claim20.dynamics.xreplace(sub20).xreplace({u: 0 for u in claim20.inputs}))
    ok = st_t is ph.Status.PROVED and st_c is ph.Status.PROVED
    out.append(
        Finding(
            "T6",
            "(20) closed loop",
            "the equilibria of the closed loop of (20) have zbar = 0",
            f"graph={graph}, phi*=pi/2",
            ph.Status.REFUTED if ok else ph.Status.INCONCLUSIVE,
            "the same family as T5 (without z^d) is an equilibrium of plant + law (20) "
            f"({msg_t}) and of its printed pH form ({msg_c})",
        )
    )
    return out


def _drift_candidate(B, claim) -> dict:
    """pbar = 0, w = 0 (no dissipation), headings that differ, zbar_j along the difference of
    the nominal front-end velocities: there dH/dt = v* sum_j (K^f zbar_j) . (delta cos, delta sin)."""
    N, M = B.shape
    S = {s.name: s for s in claim.states}
    heads = [0.4 * (-1) ** i * (i + 1) / N for i in range(N)]
    pt = {s: 0.0 for s in claim.states}
    for i in range(N):
        pt[S[f"phibar_{i + 1}"]] = heads[i]
    for j in range(M):
        h, t = paper._ends(B, j)
        ph_h, ph_t = np.pi / 2 + heads[h], np.pi / 2 + heads[t]
        zx, zy = 0.1 * (np.cos(ph_h) - np.cos(ph_t)), 0.1 * (np.sin(ph_h) - np.sin(ph_t))
        pt[S[f"zbar_x_{j + 1}"]], pt[S[f"zbar_y_{j + 1}"]] = zx, zy
        pt[S[f"zd_x_{j + 1}"]], pt[S[f"zd_y_{j + 1}"]] = zx, zy  # k^d = 1 at Section IV: w = 0
    return pt


def _equilibrium_with_formation_error(B, claim) -> dict:
    """A family of equilibria: along-track formation errors zbar_y = (a_1, ..., a_M) (free
    symbols; for a ring the last is minus the sum of the others) balanced by qbar_y, for
    phi* = pi/2."""
    Pp = paper.params()
    N, M = B.shape
    S = {s.name: s for s in claim.states}
    vals = list(sp.symbols(f"a_1:{M + 1}", real=True))  # free along-track errors
    if M == N:  # ring: zbar must sum to zero (sum of z and of z* vanish)
        vals[-1] = -sum(vals[:-1])
    pt = {s: sp.Integer(0) for s in claim.states}
    for j in range(M):
        pt[S[f"zbar_y_{j + 1}"]] = vals[j]
        if f"zd_y_{j + 1}" in S:  # law (24): the extension at rest, w = 0
            pt[S[f"zd_y_{j + 1}"]] = vals[j] / Pp["kd_y"]
    for i in range(N):
        pt[S[f"qbar_y_{i + 1}"]] = -sum(B[i, j] * Pp["kf_y"] * vals[j] for j in range(M))
    return pt


def _theorem_steps() -> list[Finding]:
    out = []
    Pp = paper.params()
    phi = sp.Symbol("phi", real=True)
    d = Pp["d"]
    G = paper.front_map(phi)
    Ginv = sp.Matrix([[d * sp.cos(phi), -sp.sin(phi)], [d * sp.sin(phi), sp.cos(phi)]]) / d
    st, msg = _zero_matrix(G * Ginv - sp.eye(2))
    out.append(Finding("T1", "(29)", "the printed G^-1 is the inverse of G of (19)", "", st, msg))
    qx, qy, phib = sp.symbols("qbar_x qbar_y phibar", real=True)
    ph_ = phib + Pp["phi_star"]
    a = qx * sp.cos(ph_) + qy * sp.sin(ph_)
    b = Pp["k_phi"] * sp.tanh(phib)
    F = sp.Matrix(sp.symbols("F_x F_y", real=True))  # (B (x) I) K^f zbar at this robot
    eq28 = -sp.Matrix([a, b]) - paper.front_map(ph_) * F
    eq30_derived = d * paper.front_map(ph_).inv() * eq28
    eq30_printed = sp.Matrix([sp.sin(ph_), -sp.cos(ph_)]) * b - d * F
    st, msg = _zero_matrix(sp.simplify(eq30_derived - eq30_printed))
    out.append(
        Finding(
            "T2",
            "(28)-(30)",
            "premultiplying (28) by d G^-1 gives the printed (30)",
            "",
            st,
            msg + " (the dropped terms are -d (qbar_x cos phi + qbar_y sin phi)(cos phi, sin phi))",
        )
    )
    vstar = sp.Matrix([Pp["v_star"], 0])
    st, msg = _zero_matrix(vstar - sp.Matrix([0, 1]) * Pp["v_star"])
    out.append(
        Finding(
            "T3",
            "(33)-(34)",
            "on the invariant set (M^r)^-1 p_i = (0, 1)^T v_c*",
            "",
            st,
            f"pbar = 0 gives (M^r)^-1 p = v* = (v_f*, 0)^T; {msg}",
        )
    )
    facts = []
    ok = True
    for n in range(3, 9):
        Br = sp.Matrix(ph.ring_incidence(n))
        comm = Br.T * Br == Br * Br.T
        ker = Br.nullspace()
        ker_ok = len(ker) == 1 and all(e == ker[0][0] for e in ker[0])
        sums = Br * sp.ones(n, 1) == sp.zeros(n, 1)
        ok &= comm and ker_ok and sums
        facts.append(f"N={n}: B^T B = B B^T {comm}, ker B = span(1) {ker_ok}, sum_j z_j = 0 {sums}")
    for n in range(2, 9):
        ok &= sp.Matrix(ph.line_incidence(n)).nullspace() == []
    zs = sp.Matrix(
        [
            [sp.Rational(15, 100), sp.Rational(15, 100), sp.Rational(-3, 10)],
            [sp.Rational(15, 100) * sp.sqrt(3), -sp.Rational(15, 100) * sp.sqrt(3), 0],
        ]
    )
    ok &= zs * sp.ones(3, 1) == sp.zeros(2, 1)
    out.append(
        Finding(
            "T4",
            "Thm. 1 cases 1-2",
            "line graphs: ker B = {0}; rings: B^T B = B B^T, ker B = span(1), "
            "sum of z_j = 0, and the triangle's z* sum to 0 (checked for N = 2..8, not a proof for every N)",
            "checked for N = 2..8",
            ph.Status.PROVED if ok else ph.Status.REFUTED,
            "; ".join(facts),
        )
    )
    return out


SECTIONS: list[tuple[str, Callable[[], list[Finding]]]] = [
    ("Robot model (1)-(6)", _reduction),
    ("Proposition 1: heading and velocity control (7)-(18)", _proposition1),
    (
        "Formation control, line graph of 3 robots (19)-(27)",
        lambda: _formation(ph.line_incidence(3), "line3"),
    ),
    ("Formation control, triangle (ring of 3) (19)-(27)", lambda: _formation(ph.ring_incidence(3), "ring3")),
    ("Theorem 1 proof steps (28)-(37)", _theorem_steps),
]


def run_audit() -> list[tuple[str, list[Finding]]]:
    """Compute every finding, section by section."""
    return [(title, fn()) for title, fn in SECTIONS]


def render(sections: list[tuple[str, list[Finding]]]) -> str:
    """The audit report as markdown (deterministic: no dates, no timings)."""
    lines = [
        "# Audit of the paper's claims",
        "",
        "Generated by `phsym audit` from `models/paper.py` and `models/audit.py`; do not edit by hand",
        "(`tests/test_paper.py` fails when this file is out of date). All parameters are symbolic",
        "(positive, except phi* and v_f* real). *Truth* is the plant (1) reduced by (3) (computed),",
        "plus each law as a function of what the robot measures, plus the controllers' states, in the",
        "closed-loop coordinates; *claims* are the paper's pH forms, built by phsym composition.",
        "",
        "| id | eq. | claim | variant | status |",
        "|---|---|---|---|---|",
    ]
    for _, findings in sections:
        for f in findings:
            lines.append(f"| {f.id} | {f.ref} | {f.claim} | {f.variant} | **{f.status.value.upper()}** |")
    for title, findings in sections:
        lines += ["", f"## {title}", ""]
        for f in findings:
            lines += finding_block(f, "###")
    return "\n".join(lines).rstrip() + "\n"


def finding_block(f, heading: str) -> list[str]:
    """The markdown lines of one finding: a ``heading`` line with id, reference, variant and
    status, the claim in italics, the evidence (table pipes escaped)."""
    variant = f" ({f.variant})" if f.variant else ""
    return [
        f"{heading} {f.id} {f.ref}{variant}: {f.status.value.upper()}",
        "",
        f"*{f.claim}.*",
        "",
        f.evidence.replace("|", "\\|"),
        "",
    ]
