"""The ``phsym`` command.

Subcommands (so far): ``verify TARGET`` and ``reproduce --out DIR``. Exit codes of
``verify``: 0 proved, 1 refuted, 2 inconclusive, 3 bad input.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import shutil
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import sympy as sp

from .errors import PHSymError
from .results import Status, VerificationResult
from .system import PHSystem
from .verify import verify

__all__ = ["main"]

EXIT = {Status.PROVED: 0, Status.REFUTED: 1, Status.INCONCLUSIVE: 2}
BAD_INPUT = 3


class TargetError(PHSymError, ValueError):
    """A TARGET that does not name a model factory."""


def load_factory(target: str) -> Callable[[], PHSystem]:
    """Resolve ``path/to/file.py:function`` or ``package.module:function``."""
    if ":" not in target:
        raise TargetError(f"target {target!r}: expected 'file.py:function' or 'module:function'")
    where, func = target.rsplit(":", 1)
    if where.endswith(".py"):
        path = Path(where)
        if not path.is_file():
            raise TargetError(f"target {target!r}: no file {where}")
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    else:
        try:
            module = importlib.import_module(where)
        except ImportError as exc:
            raise TargetError(f"target {target!r}: cannot import {where} ({exc})") from None
    factory = getattr(module, func, None)
    if not callable(factory):
        raise TargetError(f"target {target!r}: {where} has no function {func!r}")
    return factory


def result_json(res: VerificationResult) -> dict:
    """A JSON-ready summary of a verification result."""

    def point(p):
        return None if p is None else {str(k): v for k, v in sorted(p.items(), key=lambda kv: kv[0].name)}

    return {
        "subject": res.subject,
        "claim": res.claim,
        "status": res.status.value,
        "dHdt": None if res.dHdt is None else str(res.dHdt),
        "checks": [
            {
                "claim": c.claim,
                "status": c.status.value,
                "method": c.certificate.method if c.certificate else None,
                "counterexample": point(c.counterexample),
                "reason": c.reason,
            }
            for c in res.checks
        ],
        "certificate": str(res.certificate) if res.certificate else None,
    }


def _cmd_verify(args: argparse.Namespace) -> int:
    try:
        system = load_factory(args.target)()
        if not isinstance(system, PHSystem):
            raise TargetError(f"target {args.target!r} returned {type(system).__name__}, not a PHSystem")
        res = verify(system, require_lower_bound=args.lower_bound)
    except PHSymError as exc:
        print(f"phsym verify: {exc}", file=sys.stderr)
        return BAD_INPUT
    if args.json:
        print(json.dumps(result_json(res), indent=2))
    else:
        print(res)
        if res.certificate is not None and args.certificate:
            print(res.certificate)
    return EXIT[res.status]


def library_cases() -> list[tuple[str, PHSystem]]:
    """The verification cases of the (current, smaller) main job: textbook components and
    composites, plus deliberately broken variants that must be refuted."""
    from models import components as c

    from .compose import add_damper, network, substitute
    from .graphs import line_incidence, ring_incidence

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


def _write_atomically(out: Path, write: Callable[[Path], None]) -> None:
    """Write into a fresh temporary directory, then move it to ``out``: complete or untouched."""
    out = out.resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        write(tmp)
        if out.exists():
            backup = out.with_name(out.name + ".old")
            shutil.rmtree(backup, ignore_errors=True)
            out.rename(backup)
            tmp.rename(out)
            shutil.rmtree(backup, ignore_errors=True)
        else:
            tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from models import section_iv

    cases = library_cases()
    results = [(label, verify(s)) for label, s in cases]
    audit = _audit_text()
    runs = {name: section_iv.physical_signals(name, section_iv.simulate(name)) for name in section_iv.GRAPHS}

    def write(d: Path) -> None:
        (d / "audit.md").write_text(audit)
        generate_scenarios(list(section_iv.GRAPHS), d / "generated", build=True)
        for name, sig in runs.items():
            keys = list(sig)
            np.savetxt(
                d / f"section_iv_{name}.csv",
                np.column_stack([sig[k] for k in keys]),
                delimiter=",",
                header=",".join(keys),
                comments="",
            )
            section_iv.plot(name, sig, d / f"section_iv_{name}.png")
        (d / "verification.json").write_text(
            json.dumps([{"case": lbl, **result_json(r)} for lbl, r in results], indent=2) + "\n"
        )
        lines = ["# phsym verification report", "", "| case | claim | status |", "|---|---|---|"]
        lines += [f"| {lbl} | {r.claim} | {r.status.value.upper()} |" for lbl, r in results]
        lines += ["", "## Details", ""]
        for lbl, r in results:
            lines += [f"### {lbl}", "", "```", str(r), "```", ""]
        (d / "verification.md").write_text("\n".join(lines))

    _write_atomically(Path(args.out), write)
    for lbl, r in results:
        print(f"{r.status.value.upper():12s} {lbl}: {r.claim}")
    for name, sig in runs.items():
        final = {k: float(v[-1]) for k, v in sig.items() if k.startswith("z_")}
        print(f"section IV {name}: z(60 s) = {', '.join(f'{k}={v:.4f}' for k, v in final.items())}")
    print(f"wrote {args.out}: verification.md/.json, audit.md, generated/, section_iv_*.csv and .png")
    expected_refuted = [r for lbl, r in results if "must be refuted" in lbl]
    expected_proved = [r for lbl, r in results if "must be refuted" not in lbl]
    ok = all(r.status is Status.REFUTED for r in expected_refuted) and all(
        r.status is Status.PROVED for r in expected_proved
    )
    return 0 if ok else 1


def _audit_text() -> str:
    from models.audit import render, run_audit

    return render(run_audit())


def _cmd_audit(args: argparse.Namespace) -> int:
    text = _audit_text()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(text)
    tmp.replace(out)
    print(f"wrote {out}")
    return 0


def generate_scenarios(names: Sequence[str], out: Path, build: bool = False) -> list[Path]:
    """Write the C of each named Section IV closed loop into ``out/<name>/`` (byte-for-byte
    reproducible); with ``build``, also compile its example ``main``."""
    from models.section_iv import scenario

    from .build import compile_c
    from .codegen import generate_c

    written = []
    for name in names:
        if name == "network":  # the graph-templated C of law (24): any graph, any N at run time
            from models.formation import formation_template

            from .templated import generate_network_c

            net = generate_network_c(formation_template("24"), out / name)
            written.append(net.directory)
            if build:
                exe = compile_c([net.main, *net.sources], f"{net.prefix}_main", shared=False)
                print(f"built {exe}")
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


def _cmd_generate(args: argparse.Namespace) -> int:
    try:
        dirs = generate_scenarios(args.scenarios, Path(args.out), build=args.build)
    except PHSymError as exc:
        print(f"phsym generate: {exc}", file=sys.stderr)
        return BAD_INPUT
    for d in dirs:
        print(f"wrote {d}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="phsym", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    v = sub.add_parser("verify", help="verify a model factory: structure and passivity")
    v.add_argument("target", help="models/file.py:function or package.module:function")
    v.add_argument("--json", action="store_true", help="machine-readable output")
    v.add_argument("--certificate", action="store_true", help="print the full certificate")
    v.add_argument("--lower-bound", action="store_true", help="also prove H >= 0")
    v.set_defaults(func=_cmd_verify)
    a = sub.add_parser("audit", help="write the audit of the paper's claims (markdown)")
    a.add_argument("--out", default="docs/audit.md", help="report path (default docs/audit.md)")
    a.set_defaults(func=_cmd_audit)
    g = sub.add_parser(
        "generate", help="write the C of Section IV closed loops (line, triangle) or the templated network"
    )
    g.add_argument("scenarios", nargs="+", help="line, triangle and/or network (law (24), any graph)")
    g.add_argument("--out", required=True, help="output directory (one subdirectory per scenario)")
    g.add_argument("--build", action="store_true", help="also compile each example main")
    g.set_defaults(func=_cmd_generate)
    r = sub.add_parser("reproduce", help="run the main job and write its results")
    r.add_argument("--out", required=True, help="output directory (replaced atomically)")
    r.set_defaults(func=_cmd_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``phsym`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
