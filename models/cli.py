"""The paper's commands of ``phsym``: ``audit``, ``generate``, ``simulate``, ``sweep``,
``reproduce``, and ``phsym verify SCENARIO``.

:mod:`phsym.cli` is generic; this module adds the paper's pipeline to it through the
``phsym.commands`` entry point of pyproject.toml (``paper = "phsym.models.cli:register"``), the
way any package adds its own commands (see :class:`phsym.cli.Commands`). The paper's modules are
imported when a command runs, not when ``phsym --help`` lists the commands.

Exit codes are those of :mod:`phsym.cli`; ``--out`` goes through :mod:`phsym.outdir`.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import sympy as sp

from phsym.cli import BAD_INPUT, FORCE_HELP, OUT_HELP, Commands, TargetError, result_json
from phsym.errors import PHSymError
from phsym.outdir import output_dir, output_file
from phsym.results import Status
from phsym.system import PHSystem
from phsym.verify import verify

__all__ = [
    "BUILTIN_GENERATE",
    "REPRODUCE_SCENARIOS",
    "generate_controllers",
    "generate_fmus",
    "generate_scenarios",
    "library_cases",
    "register",
    "verify_scenario",
    "write_run",
]


def verify_scenario(spec: str) -> list[dict]:
    """The checks of ``phsym verify SCENARIO``: the claimed pH closed loop of the scenario's
    law on its graph (structure and passivity), matching against the true loop (plant + law),
    the information pattern of the law, and dH/dt <= 0 along the true loop at the scenario's
    parameter values. Each entry: check, status, detail."""
    from phsym.information import information_violations
    from phsym.models import paper
    from phsym.models.scenario import load_scenario
    from phsym.verify import verify_dynamics, verify_match

    sc = load_scenario(spec)
    if sc.robots > 12:
        raise TargetError(
            f"scenario {sc.name!r}: {sc.robots} robots; the symbolic checks of the unrolled loop are "
            "limited to 12 (the kernels are the same for any N: verify ring_N with robots <= 12)"
        )
    B = sc.graph_obj.incidence()
    out = []
    claim = paper.formation_claim(B, sc.law, sc.friction, sc.potential)
    res = verify(claim)
    out.append(
        {
            "check": f"claimed pH form of law ({sc.law}): J skew, R >= 0, dH/dt <= y^T u",
            "status": res.status,
            "detail": str(res).splitlines()[0],
        }
    )
    truth = paper.formation_truth(B, sc.law, sc.friction, sc.potential, sc.feedforward)
    m = verify_match(truth.field, claim, extra_params=truth.params)
    why = m.reason or "exact"
    out.append(
        {
            "check": "matching: plant + law equals the claimed closed loop",
            "status": m.status,
            "detail": why if len(why) < 400 else why[:400] + " ... (see phsym audit)",
        }
    )
    bad = information_violations(truth.laws, truth.signals, truth.params, truth.velocity_signals)
    out.append(
        {
            "check": "information pattern (own position/heading, neighbours' relative positions, "
            "no velocities)",
            "status": Status.REFUTED if bad else Status.PROVED,
            "detail": "; ".join(bad) if bad else "every law uses allowed signals only",
        }
    )
    P = paper.params()
    sub = {
        P[k]: sp.nsimplify(v) if k == "phi_star" else sp.Rational(repr(v))
        for k, v in sc.values.items()
        if k in P
    }
    sub[P["phi_star"]] = sp.pi / 2 if abs(sc.values["phi_star"] - np.pi / 2) < 1e-15 else sub[P["phi_star"]]
    field = truth.field.xreplace(sub)
    H = claim.hamiltonian.xreplace(sub)
    from phsym.models.audit import _drift_candidate

    guess = _drift_candidate(B, claim)  # headings apart, zbar along the nominal drift, w = 0
    for key in list(guess):
        if key.name.startswith("zd_"):
            guess[key] = guess[key] / sc.values[f"kd_{key.name[3]}"]
    d = verify_dynamics(field, truth.states, H, (), candidates=[guess])
    detail = d.reason or ""
    if d.status is Status.REFUTED:
        value = sp.N(
            field.dot(sp.Matrix([sp.diff(H, x) for x in truth.states])).xreplace(d.counterexample), 4
        )
        detail = f"dH/dt = {value} > 0 at a state with pbar = 0 (re-checked at 50 digits)"
    out.append(
        {
            "check": "dH/dt <= 0 along the true loop at the scenario's values",
            "status": d.status,
            "detail": detail,
        }
    )
    return out


def library_cases() -> list[tuple[str, PHSystem]]:
    """The verification cases of the (current, smaller) main job: textbook components and
    composites, plus deliberately broken variants that must be refuted."""
    from phsym.compose import add_damper, network, substitute
    from phsym.graphs import line_incidence, ring_incidence
    from phsym.models import components as c

    rlc = c.series_rlc()
    r = rlc.params[2]
    msd = c.mass_spring_damper()
    d = sp.Symbol("d", positive=True)
    return [
        ("mass-spring-damper", msd),
        ("series RLC", rlc),
        ("DC motor", c.dc_motor()),
        ("chain of 3 masses", network(line_incidence(3), c.mass("m"), c.spring("s"), "force", "in")),
        ("ring of 6 masses", network(ring_incidence(6), c.mass("m"), c.spring("s"), "force", "in")),
        ("negative resistor (must be refuted)", substitute(rlc, {r: -r}, name="negative_resistor")),
        (
            "negative damper (must be refuted)",
            add_damper(msd, msd.port("force"), [[-d]], params=(d,), name="negative_damper"),
        ),
    ]


REPRODUCE_SCENARIOS = ("line", "triangle", "line_noise", "triangle_noise", "ring_failure", "ring_N")


def _cmd_reproduce(args: argparse.Namespace) -> int:
    import time

    from phsym.models import figures
    from phsym.models.scenario import load_scenario, run_scenario

    start = time.perf_counter()
    target = output_dir(args.out, "reproduce", force=args.force)
    cases = library_cases()
    results = [(label, verify(s)) for label, s in cases]
    audit = _audit_text()
    runs = {}
    for name in REPRODUCE_SCENARIOS:
        runs[name] = run_scenario(load_scenario(name))
        print(f"simulated {name} ({runs[name].wall_time:.1f} s)")

    def write(d: Path) -> None:
        (d / "audit.md").write_text(audit)
        generate_scenarios(["line", "triangle", "network"], d / "generated", build=True)
        for name, run in runs.items():
            sub = d / "scenarios" / name
            sub.mkdir(parents=True)
            write_run(run, sub)
        figures.plot_trajectories([runs["line"], runs["triangle"]], d / "fig2_trajectories.png")
        figures.plot_signals(runs["line"], d / "fig3_line.png")
        figures.plot_signals(runs["triangle"], d / "fig4_triangle.png")
        figures.plot_energy(runs["triangle"], d / "energy_triangle.png")
        figures.plot_trajectories([runs["ring_failure"]], d / "ring_failure.png")
        figures.animate(runs["triangle"], d / "triangle.gif")
        (d / "verification.json").write_text(
            json.dumps([{"case": lbl, **result_json(r)} for lbl, r in results], indent=2) + "\n"
        )
        lines = ["# phsym verification report", "", "| case | claim | status |", "|---|---|---|"]
        lines += [f"| {lbl} | {r.claim} | {r.status.value.upper()} |" for lbl, r in results]
        lines += ["", "## Details", ""]
        for lbl, r in results:
            lines += [f"### {lbl}", "", "```", str(r), "```", ""]
        (d / "verification.md").write_text("\n".join(lines))
        lines = ["# Scenarios (true closed loops; objectives at 1 %, conventions)", ""]
        lines += [
            "| scenario | robots | heading met at | velocity met at | formation met at | "
            "final formation error [m] | max dH/dt [W] | wall [s] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for name, run in runs.items():
            met = [
                ("never" if run.met_at[k] is None else f"{run.met_at[k]:.3f} s")
                for k in ("heading", "velocity", "formation")
            ]
            lines.append(
                f"| {name} | {run.scenario.robots} | {' | '.join(met)} | "
                f"{run.final_error['formation']:.4g} | {run.max_dHdt:.3g} | {run.wall_time:.1f} |"
            )
        (d / "scenarios.md").write_text("\n".join(lines) + "\n")

    target.write(write)
    for lbl, r in results:
        print(f"{r.status.value.upper():12s} {lbl}: {r.claim}")
    for name, run in runs.items():
        met = ", ".join(f"{k} {'never' if v is None else f'{v:.3f} s'}" for k, v in run.met_at.items())
        print(f"{name}: met at {met}; final formation error {run.final_error['formation']:.4g} m")
    print(
        f"wrote {args.out} in {time.perf_counter() - start:.0f} s: verification.md/.json, audit.md, "
        "generated/, scenarios/<name>/ (summary.json, states, figures), scenarios.md, fig2-4, "
        "energy_triangle.png, ring_failure.png, triangle.gif"
    )
    expected_refuted = [r for lbl, r in results if "must be refuted" in lbl]
    expected_proved = [r for lbl, r in results if "must be refuted" not in lbl]
    ok = all(r.status is Status.REFUTED for r in expected_refuted) and all(
        r.status is Status.PROVED for r in expected_proved
    )
    return 0 if ok else 1


def _audit_text() -> str:
    from phsym.models.audit import render, run_audit

    return render(run_audit())


def _cmd_audit(args: argparse.Namespace) -> int:
    if args.corrections:
        return _cmd_corrections(args)
    out = args.out or "docs/audit.md"
    target = output_file(out, signature="Generated by `phsym audit`", force=args.force)
    target.write_text(_audit_text())
    print(f"wrote {out}")
    return 0


def _cmd_corrections(args: argparse.Namespace) -> int:
    from phsym.models.corrections_report import render, run_corrections, write_figures

    out = Path(args.out or "docs/corrections.md")
    target = output_file(out, signature="Generated by `phsym audit --corrections`", force=args.force)
    result = run_corrections()
    figures = write_figures(result["runs"], out.parent / "figures")
    target.write_text(render(result))
    print(f"wrote {out} and {len(figures)} figures in {out.parent / 'figures'}")
    return 0


BUILTIN_GENERATE = ("line", "triangle", "network")
"""``phsym generate`` names that are not scenario files: the unrolled Section IV C of line and
triangle, and the templated network C of law (24)."""


def generate_scenarios(
    names: Sequence[str], out: Path, build: bool = False, overrides: Sequence[str] = ()
) -> list[Path]:
    """Write the C of each named Section IV closed loop into ``out/<name>/`` (byte-for-byte
    reproducible); with ``build``, also compile its example ``main``. ``overrides``
    (``key=value``, as for ``phsym simulate --set``) apply to the scenarios, not to
    :data:`BUILTIN_GENERATE`."""
    from phsym.build import compile_c
    from phsym.codegen import generate_c
    from phsym.models.section_iv import scenario

    written = []
    for name in names:
        if name == "network":  # the graph-templated C of law (24): any graph, any N at run time
            from phsym.models.formation import formation_template
            from phsym.templated import generate_network_c

            net = generate_network_c(formation_template("24"), out / name)
            written.append(net.directory)
            if build:
                exe = compile_c([net.main, *net.sources], f"{net.prefix}_main", shared=False)
                print(f"built {exe}")
            continue
        if name not in ("line", "triangle"):  # any scenario: the templated C + its input
            written.append(_generate_from_scenario(name, out, build, overrides))
            continue
        sc = scenario(name)
        gen = generate_c(
            sc.system,
            out / name,
            x0=sc.x0,
            params=sc.params,
            method="implicit",
            dt=1e-3,
            t_final=60.0,
            every=100,
        )
        written.append(gen.directory)
        if build:
            exe = compile_c([gen.main, *gen.sources], f"{gen.prefix}_main", shared=False)
            print(f"built {exe}")
    return written


def _generate_from_scenario(spec: str, out: Path, build: bool, overrides: Sequence[str] = ()) -> Path:
    """The graph-templated C of a scenario's closed loop (with ``key=value`` overrides),
    ``input.txt`` for its example main (graph, parameters, initial state) and ``run.sh``; noise
    and failure are not in the C."""
    from phsym.build import compile_c
    from phsym.models.scenario import initial_state, load_scenario
    from phsym.templated import generate_network_c

    sc = load_scenario(spec, overrides)
    tmpl = sc.template()
    d = out / sc.name
    gen = generate_network_c(tmpl, d)
    net = tmpl.on(sc.graph_obj)
    p = net.param_vector({s.name: sc.values[s.name] for s in net.params})
    x0 = initial_state(sc, net)
    g = net.graph
    lines = [f"{g.n_nodes} {g.n_edges}"] + [f"{h} {t}" for h, t in zip(g.head, g.tail, strict=True)]
    lines += [" ".join(repr(float(v)) for v in p), " ".join(repr(float(v)) for v in x0)]
    (d / "input.txt").write_text("\n".join(lines) + "\n")
    method = "rk4" if sc.integrator == "c_rk4" else "implicit"
    (d / "states.txt").write_text("\n".join(f"x{k} {n}" for k, n in enumerate(net.state_names)) + "\n")
    # the main's static storage sized for this graph (its defaults hold 1024 nodes, 2048 edges)
    sizes = (f"-DMAX_NODES={g.n_nodes}", f"-DMAX_EDGES={max(g.n_edges, 1)}")
    from phsym.build import STRICT_FLAGS

    # builds main from the C beside it, every time (no stale binary: the C may have been
    # generated again), as the library builds it, then runs it (a user's run.sh called a
    # ./main that only the cache held)
    (d / "run.sh").write_text(
        '#!/bin/sh\nset -e\ncd "$(dirname "$0")"\n'
        f"${{CC:-cc}} {' '.join(STRICT_FLAGS)} {' '.join(sizes)} *.c -lm -o main\n"
        f"./main {method} {sc.dt} "
        f"{float(sc.t_final)!r} {round(sc.sample_dt / sc.dt)} < input.txt\n"
    )
    if sc.noise or sc.failure:
        print(f"note: {sc.name}: the generated main runs the nominal loop (no noise, no failure)")
    if build:
        exe = compile_c(
            [gen.main, *gen.sources], f"{gen.prefix}_main", shared=False, flags=(*STRICT_FLAGS, *sizes)
        )
        print(f"built {exe}")
    return d


def generate_fmus(
    names: Sequence[str], out: Path, build: bool = True, overrides: Sequence[str] = ()
) -> list[Path]:
    """Write each scenario's closed loop (its template on its graph, parameters, initial state and
    step) as a co-simulation FMU ``out/<name>/<name>.fmu`` (FMI 2.0, phsym's SDIRK3, or RK4 for
    ``integrator = "c_rk4"``, inside); with ``build`` False, the FMU holds only the sources.
    ``overrides`` (``key=value``) apply to every scenario, as for ``phsym simulate --set``."""
    from phsym.casadi_export import ExportError
    from phsym.fmu import export_fmu
    from phsym.models.scenario import initial_state, load_scenario

    written = []
    for spec in names:
        if spec == "network":
            raise ExportError("network is a template without a graph: --fmu needs a scenario (line, ...)")
        sc = load_scenario(spec, overrides)
        net = sc.template().on(sc.graph_obj)
        d = out / sc.name
        d.mkdir(parents=True, exist_ok=True)
        fmu = export_fmu(
            net,
            d / f"{sc.name}.fmu",
            "cs",
            params={s.name: sc.values[s.name] for s in net.params},
            x0=initial_state(sc, net),
            method="rk4" if sc.integrator == "c_rk4" else "implicit",
            dt=sc.dt,
            binary=build,
        )
        if sc.noise or sc.failure:
            print(f"note: {sc.name}: the FMU holds the nominal loop (no noise, no failure)")
        written.append(fmu.path)
    return written


def generate_controllers(names: Sequence[str], out: Path, build: bool = False) -> list[Path]:
    """Write each robot's controller of law (24) for the Section IV ``line`` or ``triangle`` into
    ``out/<name>/`` (byte-for-byte reproducible): ``<name>_controller.h/.c`` (the firmware part),
    ``<name>_controller_main.c`` (a stdio test driver), ``BUILD.md`` (build commands, how to call
    it); with ``build``, also compile the driver."""
    from phsym.build import STRICT_FLAGS, compile_c
    from phsym.controller import generate_controller_c
    from phsym.models.controller import controller_values, paper_controllers
    from phsym.models.section_iv import GRAPHS

    written = []
    for name in names:
        if name not in GRAPHS:
            raise PHSymError(f"--controller: scenario {name!r}: expected one of {sorted(GRAPHS)}")
        B, _ = GRAPHS[name]
        gen = generate_controller_c(
            paper_controllers(B),
            out / name,
            controller_values(name),
            prefix=f"{name}_controller",
            description=f"Section IV {name}: law (24) with the dynamic extension (23), per robot",
        )
        (out / name / "BUILD.md").write_text(_controller_readme(gen))
        written.append(gen.directory)
        if build:
            flags = (*STRICT_FLAGS, "-lm")
            exe = compile_c(
                [gen.main, gen.source, gen.header], f"{gen.prefix}_main", shared=False, flags=flags
            )
            print(f"built {exe}")
    return written


def _controller_readme(gen) -> str:
    p, c0 = gen.prefix, gen.controllers[0]
    return f"""# {p}: each robot's controller

Generated by `phsym generate ... --controller`; do not edit. `{p}.c` / `{p}.h` are the firmware
part (C99, no heap, no globals, no I/O, only `<math.h>`); `{p}_main.c` is a test driver (stdio).
The layouts of the measurement, state and output structs are documented in `{p}.h`.

## Build

Native, double and float:

    cc -std=c99 -O2 -Wall -Wextra -Werror -pedantic -c {p}.c
    cc -std=c99 -O2 -Wall -Wextra -Werror -pedantic -DPHSYM_REAL_FLOAT -c {p}.c

Cortex-M4F (Thumb-2, FPv4-SP hard float; zig's plain `cortex_m4` has no FPU), with `ziglang`:

    python -m ziglang cc -target thumb-linux-musleabihf -mcpu=cortex_m4+vfp4d16sp -std=c99 -O2 \\
        -Wall -Wextra -Werror -pedantic -DPHSYM_REAL_FLOAT -c {p}.c

The test driver as a static ARM Linux executable, run under `qemu-arm` (Debian `qemu-user`);
stdin: records `<robot index from 0> <dt> <own...> <nb[0]...> ...`, stdout: `<status> <u...>`:

    python -m ziglang cc -target arm-linux-musleabihf -static -std=c99 -O2 \\
        {p}_main.c {p}.c -lm -o {p}_main_arm
    qemu-arm ./{p}_main_arm < records.txt

## Call it from firmware

```c
#include "{p}.h"

static {p}_state state; /* one per robot, in your own storage */

void controller_start(void) {{ {p}_{c0}_init(&state); }}

/* every sampling period dt: */
int controller_tick(const {p}_measurement *m, real dt, {p}_output *u)
{{
    return {p}_{c0}_step(&state, m, dt, u);  /* {p.upper()}_OK (0) or an error code */
}}
```
"""


def _cmd_generate(args: argparse.Namespace) -> int:
    overrides = args.set or []
    if overrides:
        fixed = [] if args.fmu else [n for n in args.scenarios if n in BUILTIN_GENERATE]
        if args.controller or fixed:
            what = "--controller" if args.controller else f"{fixed} (fixed C; give a scenario file such as "
            what += "" if args.controller else "models/scenarios/line.toml)"
            print(
                f"phsym generate: --set applies to scenarios (TOML path or bundled name), not to {what}",
                file=sys.stderr,
            )
            return BAD_INPUT
        from phsym.models.scenario import load_scenario

        for name in args.scenarios:  # every key checked before anything is written
            load_scenario(name, overrides)
    target = output_dir(args.out, "generate", force=args.force)
    dirs: list[Path] = []
    if args.controller and args.fmu:
        raise PHSymError("generate: --controller and --fmu exclude each other")

    def write(d: Path) -> None:
        if args.controller:
            made = generate_controllers(args.scenarios, d, build=args.build)
        elif args.fmu:
            made = generate_fmus(args.scenarios, d, build=args.build, overrides=overrides)
        else:
            made = generate_scenarios(args.scenarios, d, build=args.build, overrides=overrides)
        dirs.extend(p.relative_to(d) for p in made)

    target.write(write, prune="touched")  # other scenarios' subdirectories stay
    for d in dirs:
        print(f"wrote {Path(args.out) / d}")
    return 0


def write_run(run, d: Path, figures: bool = True) -> None:
    """A simulated scenario into ``d``: states.npz / states.csv (samples every sample_dt),
    summary.json (schema in the README) and, with ``figures``, signals.png (Figs. 3-4 style),
    trajectories.png (Fig. 2 style) and energy.png."""
    from phsym.models import figures as fig
    from phsym.models.scenario import summary

    sig = run.signals
    cols, data = ["t"], [run.t[:, None]]
    for key, arr in sig.items():
        if arr.ndim == 1:
            cols.append(key)
            data.append(arr[:, None])
        else:
            cols += [f"{key}_{i + 1}" for i in range(arr.shape[1])]
            data.append(arr)
    table = np.hstack(data)
    np.savez_compressed(d / "states.npz", t=run.t, **sig)
    np.savetxt(d / "states.csv", table, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
    (d / "summary.json").write_text(json.dumps(summary(run), indent=2) + "\n")
    if figures:
        fig.plot_signals(run, d / "signals.png")
        fig.plot_trajectories([run], d / "trajectories.png")
        fig.plot_energy(run, d / "energy.png")


def _cmd_simulate(args: argparse.Namespace) -> int:
    from phsym.models.scenario import load_scenario, run_scenario
    from phsym.simulate import IntegratorError

    try:
        sc = load_scenario(args.scenario, args.set or [])
    except PHSymError as exc:
        print(f"phsym simulate: {exc}", file=sys.stderr)
        return BAD_INPUT
    target = output_dir(args.out, "simulate", force=args.force)  # before the long run
    try:
        run = run_scenario(sc, progress=args.progress)
    except IntegratorError as exc:
        print(f"phsym simulate: {exc}", file=sys.stderr)
        return 1
    comparison = None
    if sc.controller == "sil":  # and the same scenario in continuous time, to compare with
        from dataclasses import replace

        from phsym.models import sil

        try:
            reference = run_scenario(replace(sc, controller="continuous"))
        except IntegratorError as exc:
            print(f"phsym simulate: the continuous-time reference: {exc}", file=sys.stderr)
            return 1
        comparison = sil.compare_runs(run, reference)

    def write(d: Path) -> None:
        write_run(run, d, figures=not args.no_figures)
        if comparison is not None:
            (d / "sil_comparison.json").write_text(json.dumps(comparison, indent=2) + "\n")
            if not args.no_figures:
                sil.plot_runs(run, reference, d / "sil_vs_continuous.png")

    target.write(write)
    print(
        f"{sc.name}: {sc.robots} robots, {len(sc.zstar)} edges, {sc.t_final:g} s "
        f"in {run.wall_time:.2f} s ({sc.integrator})"
    )
    for note in run.notes:
        print(f"  {note}")
    if comparison is not None:
        diff = ", ".join(f"{k} {v:.3g}" for k, v in comparison["max_abs_difference"].items())
        print(f"  SIL vs continuous time, max |difference|: {diff}")
    for k, v in run.met_at.items():
        met = "never (not within 1 % at the end)" if v is None else f"from t = {v:.3f} s"
        print(f"  {k:9s} met {met}; final error {run.final_error[k]:.3g}")
    print(f"  max dH/dt = {run.max_dHdt:.3g}")
    extra = ", sil_comparison.json" if comparison is not None else ""
    print(f"wrote {args.out}: summary.json, states.npz/.csv{extra}" + ("" if args.no_figures else ", *.png"))
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from phsym.models.scenario import parse_override
    from phsym.models.sweep import plot_sweep, run_sweep, write_table
    from phsym.sweeps import grid, seeds

    try:
        if bool(args.grid) == (args.samples is not None):
            raise TargetError("sweep: give --grid key=v1,v2,... (one or more) or --samples N, not both")
        if args.grid:
            axes = {}
            for g in args.grid:
                if "=" not in g:
                    raise TargetError(f"--grid {g!r}: expected key=v1,v2,... or key=[v1, v2]")
                key, text = (t.strip() for t in g.split("=", 1))
                if key in axes:
                    raise TargetError(f"--grid {key}: given twice (one --grid per key)")
                items = [text] if text.startswith("[") else text.split(",")
                vals = [parse_override(f"{key}={item}")[1] for item in items]
                axes[key] = vals[0] if text.startswith("[") else vals
            cases = grid(**axes)
            keys = list(axes)
        else:
            cases = seeds(args.samples, args.seed, args.vary)
            keys = [args.vary]
        out = Path(args.out)
        target = output_dir(args.out, "sweep", force=args.force)
        rows = run_sweep(
            args.scenario,
            cases,
            args.set or [],
            store=target.store("cases"),
            workers=args.workers,
            client=args.scheduler,
            progress=args.progress,
        )
    except PHSymError as exc:
        print(f"phsym sweep: {exc}", file=sys.stderr)
        return BAD_INPUT

    def write(d: Path) -> None:
        write_table(rows, d / "table.csv", keys)
        plot_sweep(rows, keys, d / "sweep.png", title=f"{args.scenario}: {len(rows)} cases")

    target.write(write)  # cases/ (the store) is kept
    failed = [r for r in rows if r.get("error")]
    resumed = sum(bool(r.get("resumed")) for r in rows)
    wall = sum(r["wall_time"] for r in rows if not r.get("resumed"))
    print(
        f"{len(rows)} cases ({resumed} resumed from {out / 'cases'}, {len(failed)} failed); "
        f"{wall:.1f} s of case time; wrote {out / 'table.csv'} and {out / 'sweep.png'}"
    )
    for r in failed[:5]:
        print(f"  failed: {', '.join(f'{k}={r.get(k)}' for k in keys)}: {r['error']}")
    if rows and len(failed) == len(rows):
        print(f"phsym sweep: all {len(rows)} cases failed", file=sys.stderr)
        return 1
    return 0


def register(commands: Commands) -> None:
    """Add the paper's commands to ``phsym`` (the ``phsym.commands`` entry point ``paper``):
    ``audit``, ``generate``, ``simulate``, ``sweep``, ``reproduce``, and scenarios as TARGETs of
    ``phsym verify`` (:func:`verify_scenario`)."""
    commands.verify_targets(verify_scenario, "a scenario (bundled name or .toml: matching, information)")
    a = commands.add("audit", _cmd_audit, help="write the audit of the paper's claims (markdown)")
    a.add_argument(
        "--out",
        default=None,
        help="report file (default docs/audit.md, with --corrections docs/corrections.md); an existing file "
        "is replaced only if phsym audit wrote it",
    )
    a.add_argument("--force", action="store_true", help="replace an existing file phsym did not write")
    a.add_argument(
        "--corrections",
        action="store_true",
        help="write the checks and simulations of the candidate corrections (issue 18) instead, with "
        "figures in the report's figures/ directory",
    )
    g = commands.add(
        "generate",
        _cmd_generate,
        help="write the C of Section IV closed loops (line, triangle) or the templated network",
    )
    g.add_argument(
        "scenarios",
        nargs="+",
        help="line, triangle (unrolled Section IV C), network (the templated law (24)), or any scenario "
        "(TOML path or bundled name: templated C + input.txt for its main)",
    )
    g.add_argument("--out", required=True, help=OUT_HELP + "; one subdirectory per scenario")
    g.add_argument("--force", action="store_true", help=FORCE_HELP)
    g.add_argument("--no-build", dest="build", action="store_false", help="skip compiling the example mains")
    g.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario entry (value read as TOML), as for simulate: e.g. robots=10000",
    )
    g.add_argument(
        "--controller",
        action="store_true",
        help="write each robot's controller (law (24), standalone C99 for firmware) instead of the closed "
        "loop: line, triangle",
    )
    g.add_argument(
        "--fmu",
        action="store_true",
        help="write each scenario's closed loop as a co-simulation FMU (FMI 2.0) <name>/<name>.fmu instead",
    )
    s = commands.add("simulate", _cmd_simulate, help="simulate a scenario (TOML file or bundled name)")
    s.add_argument("scenario", help="path to a .toml file, or a bundled name (line, triangle, ring_N, ...)")
    s.add_argument("--out", required=True, help=OUT_HELP)
    s.add_argument("--force", action="store_true", help=FORCE_HELP)
    s.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override a scenario entry (value read as TOML)"
    )
    s.add_argument("--no-figures", action="store_true", help="skip the figures")
    s.add_argument("--progress", action="store_true", help="show a progress bar")
    w = commands.add("sweep", _cmd_sweep, help="run a scenario over a grid of values or over noise seeds")
    w.add_argument("scenario", help="path to a .toml file, or a bundled name")
    w.add_argument("--out", required=True, help=OUT_HELP + "; cases/ is the resumable store")
    w.add_argument("--force", action="store_true", help=FORCE_HELP)
    w.add_argument("--grid", action="append", metavar="KEY=V1,V2,...", help="a grid axis (repeatable)")
    w.add_argument("--samples", type=int, help="Monte Carlo: this many seeds")
    w.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    w.add_argument("--vary", default="noise.seed", help="the key the seeds go to (default noise.seed)")
    w.add_argument("--set", action="append", metavar="KEY=VALUE", help="override for every case")
    w.add_argument("--workers", type=int, default=1, help="processes on this machine")
    w.add_argument("--scheduler", help="a Dask scheduler address (tcp://host:port): run there")
    w.add_argument("--progress", action="store_true", help="show a progress bar")
    r = commands.add("reproduce", _cmd_reproduce, help="run the main job and write its results")
    r.add_argument("--out", required=True, help=OUT_HELP)
    r.add_argument("--force", action="store_true", help=FORCE_HELP)
