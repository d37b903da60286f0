"""The ``phsym`` command.

The library's own subcommand is ``verify`` (of a model factory ``file.py:function`` or
``package.module:function``); ``--version``, ``-v``/``-q`` and the exit codes below are common to
all. Other packages add subcommands through the ``phsym.commands`` entry-point group: each entry
point names a function ``register(commands)`` that receives a :class:`Commands` and adds its
subcommands (and, optionally, other kinds of ``verify`` TARGET). A package declares it in its
pyproject.toml::

    [project.entry-points."phsym.commands"]
    mytool = "mypackage.cli:register"

and writes::

    def register(commands):
        p = commands.add("hello", run, help="say hello")  # an argparse.ArgumentParser
        p.add_argument("--name", default="world")

    def run(args):  # the exit code
        print(f"hello {args.name}")
        return 0

This is how the paper's pipeline (``audit``, ``generate``, ``simulate``, ``sweep``, ``reproduce``,
``verify SCENARIO``) is added: the entry point ``paper`` of phsym's own pyproject.toml,
:func:`phsym.models.cli.register`. This module does not import :mod:`phsym.models`. A package
whose entry point fails to load or to register is reported on stderr (the commands it added
before the failure stay); the other commands work.

The paper's commands write through :mod:`phsym.outdir`: ``--out`` is a new directory, an empty
one, or one the same command wrote before (it holds ``.phsym-output``); phsym replaces only its
own files there and never deletes anything else. ``.``, ``..``, ``""``, the root, the home
directory, a repository root and symbolic links are refused; ``--force`` writes into another
non-empty directory without deleting anything.

Exit codes (all subcommands; the verdicts 0-2 are those of ``verify``):

- 0: proved (``verify``), or done;
- 1: refuted (``verify``), or the run's own check failed (``simulate``: the integrator failed;
  ``reproduce``: a case did not get its expected verdict);
- 2: inconclusive (``verify``);
- 3: bad input or environment: an unknown target or scenario, an invalid model, a refused
  ``--out``, no C compiler, an unreadable file;
- 4: the target crashed while being imported or called (``SyntaxError``, ``TypeError``, ...),
  or phsym itself did (a traceback is printed);
- 64: wrong command-line usage (``EX_USAGE``; argparse's own 2 would read as inconclusive).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata
import importlib.util
import json
import logging
import sys
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from ._deadline import DEFAULT_TIME_LIMIT
from .errors import PHSymError
from .results import Status, VerificationResult
from .system import PHSystem
from .verify import verify

__all__ = ["BAD_INPUT", "CRASHED", "EXIT", "USAGE", "Commands", "command_entry_points", "main"]

EXIT = {Status.PROVED: 0, Status.REFUTED: 1, Status.INCONCLUSIVE: 2}
BAD_INPUT = 3
"""Bad input or environment (unknown target, invalid model, refused --out, no C compiler)."""
CRASHED = 4
"""The target (or phsym) raised an exception that is neither a verdict nor a rejection."""
USAGE = 64
"""Wrong command-line usage (``EX_USAGE`` of sysexits.h)."""

EXIT_CODES = f"""exit codes:
  0   proved (verify), or done
  1   refuted (verify); simulate: the integrator failed; reproduce: a case missed its verdict
  2   inconclusive (verify)
  {BAD_INPUT}   bad input or environment: unknown target/scenario, invalid model, refused --out,
      no C compiler, unreadable file
  {CRASHED}   the target crashed while imported or called (or phsym did; traceback printed)
  {USAGE}  wrong command-line usage
"""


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
        if spec is None or spec.loader is None:
            raise TargetError(f"target {target!r}: {where} cannot be loaded as a Python module")
        module = importlib.util.module_from_spec(spec)
        # the file's folder first on the path, as `python file.py` puts it: a user's factory
        # that imports its sibling module (from agent import ...) crashed with ModuleNotFoundError
        folder = str(path.resolve().parent)
        if folder not in sys.path:
            sys.path.insert(0, folder)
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
        "domain": list(res.domain),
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


Checks = Callable[[str], list[dict]]
"""A registered kind of ``verify`` TARGET: ``checks(target)`` returns the checks, each a mapping
with ``check`` (what), ``status`` (a :class:`~phsym.results.Status`) and ``detail``; it raises
a :class:`~phsym.errors.PHSymError` for a target it does not know (exit code 3)."""


def _cmd_verify(args: argparse.Namespace) -> int:
    if ":" not in args.target and args.target_checks:  # e.g. a scenario of the paper's package
        try:
            checks = args.target_checks[0](args.target)
        except (PHSymError, OSError, UnicodeDecodeError) as exc:
            print(f"phsym verify: {exc}", file=sys.stderr)
            return BAD_INPUT
        if args.json:
            print(json.dumps([{**c, "status": c["status"].value} for c in checks], indent=2))
        else:
            for c in checks:
                print(f"{c['status'].value.upper():12s} {c['check']}: {c['detail']}")
        statuses = {c["status"] for c in checks}
        if Status.REFUTED in statuses:
            return EXIT[Status.REFUTED]
        return EXIT[Status.INCONCLUSIVE] if Status.INCONCLUSIVE in statuses else EXIT[Status.PROVED]
    try:
        from .templated import Network, NetworkTemplate
        from .vector_field import VectorField

        system = load_factory(args.target)()
        if not isinstance(system, (PHSystem, Network, NetworkTemplate, VectorField)):
            # what ph.verify takes (a network was refused here)
            raise TargetError(
                f"target {args.target!r} returned {type(system).__name__}, not a PHSystem, Network, "
                "NetworkTemplate or VectorField"
            )
    except PHSymError as exc:
        print(f"phsym verify: {exc}", file=sys.stderr)
        return BAD_INPUT
    except Exception as exc:  # the target's own code failed: not a verdict
        print(f"phsym verify: target {args.target!r} crashed: {_crash_line(exc)}", file=sys.stderr)
        return CRASHED
    try:
        res = verify(system, require_lower_bound=args.lower_bound, time_limit=args.time_limit)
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


def _crash_line(exc: BaseException) -> str:
    """``Type: message (file, line n)`` of an exception, in one line."""
    msg = f"{type(exc).__name__}: {exc}"
    if not isinstance(exc, SyntaxError):
        frames = traceback.extract_tb(exc.__traceback__)
        if frames:
            msg += f" ({frames[-1].filename}, line {frames[-1].lineno})"
    return " ".join(msg.split())


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors on exit code 64 (``EX_USAGE``), apart from the verdicts."""

    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        self.exit(USAGE, f"{self.prog}: error: {message}\n")


FORCE_HELP = (
    "also write into a non-empty directory phsym did not write (or another command wrote): "
    "same-named files are overwritten, nothing else is deleted"
)
OUT_HELP = (
    "output directory: new, empty, or written by this command before (only phsym's own files "
    "are replaced); not ., .., ~, / or a repository root"
)


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value >= 0:  # (argparse's own message names the function: "invalid _seconds value")
        raise argparse.ArgumentTypeError(f"expected a number of seconds >= 0, found {text!r}")
    return value


class CommandError(PHSymError, ValueError):
    """A package's ``register`` that adds a command name twice or a second kind of TARGET."""


class Commands:
    """What the ``register(commands)`` function of a ``phsym.commands`` entry point receives.

    One per entry point and :func:`build_parser` call (nothing global); ``package`` names the
    entry point in error messages. :meth:`add` adds a subcommand,
    :meth:`verify_targets` lets ``phsym verify`` accept TARGETs that are not ``module:function``.
    The parsers are :class:`argparse.ArgumentParser` whose usage errors exit with 64; a command
    function returns the exit code, and a :class:`~phsym.errors.PHSymError` or ``OSError`` it
    raises gives 3 (``phsym NAME: message``), any other exception 4 (see the module docstring).
    """

    def __init__(
        self, subparsers: argparse._SubParsersAction, verify: argparse.ArgumentParser, package: str
    ) -> None:
        self._subparsers = subparsers
        self._verify = verify
        self._checks: list[Checks] = verify.get_default("target_checks")  # shared by every package
        self.package = package

    def add(self, name: str, func: Callable[[argparse.Namespace], int], **kwargs) -> argparse.ArgumentParser:
        """The parser of a new subcommand ``phsym NAME`` that runs ``func(args)``; ``kwargs`` go to
        ``add_parser`` (``help=``, ``description=``, ``epilog=``, ...)."""
        if name in self._subparsers.choices:
            raise CommandError(f"{self.package}: command {name!r} is already defined")
        parser = self._subparsers.add_parser(name, **kwargs)
        parser.set_defaults(func=func)
        return parser

    def verify_targets(self, checks: Checks, help: str) -> None:
        """Let ``phsym verify TARGET`` hand a TARGET without ``:`` to ``checks(target)`` (see
        :data:`Checks`); ``help`` describes those TARGETs in ``phsym verify --help``. Exit code:
        1 if a check is refuted, else 2 if one is inconclusive, else 0. One package only."""
        if self._checks:
            raise CommandError(f"{self.package}: verify TARGETs without ':' are already registered")
        self._checks.append(checks)
        for action in self._verify._actions:
            if action.dest == "target":
                action.help = f"{action.help}, or {help}"


def command_entry_points() -> list[importlib.metadata.EntryPoint]:
    """The installed ``phsym.commands`` entry points, by name."""
    return sorted(importlib.metadata.entry_points(group="phsym.commands"), key=lambda ep: ep.name)


def build_parser() -> argparse.ArgumentParser:
    """The ``phsym`` parser: ``verify``, then the commands of every ``phsym.commands`` entry
    point (:func:`command_entry_points`)."""
    parser = _Parser(
        prog="phsym",
        description=__doc__.splitlines()[0],
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"phsym {_version()}")
    noise = parser.add_mutually_exclusive_group()
    noise.add_argument("-v", "--verbose", action="count", default=0, help="more log messages (-vv: debug)")
    noise.add_argument("-q", "--quiet", action="store_true", help="log errors only")
    sub = parser.add_subparsers(dest="command", required=True)
    v = sub.add_parser(
        "verify",
        help="verify a model factory (structure, passivity), or a TARGET a package adds (a scenario)",
        epilog=EXIT_CODES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    v.add_argument("target", help="file.py:function or package.module:function (a model factory)")
    v.add_argument("--json", action="store_true", help="machine-readable output")
    v.add_argument("--certificate", action="store_true", help="print the full certificate")
    v.add_argument("--lower-bound", action="store_true", help="also prove H >= 0")
    v.add_argument(
        "--time-limit", type=_seconds, default=DEFAULT_TIME_LIMIT, metavar="SECONDS",
        help=f"seconds per check of a model factory (default {DEFAULT_TIME_LIMIT:g})",
    )  # fmt: skip
    v.set_defaults(func=_cmd_verify, target_checks=[])
    for ep in command_entry_points():
        package = f"{ep.name} ({ep.value})"
        try:
            ep.load()(Commands(sub, v, package))
        except Exception as exc:  # one broken package must not take the others down
            print(f"phsym: {package} failed to register its commands: {_crash_line(exc)}", file=sys.stderr)
    return parser


def _version() -> str:
    from . import __version__

    return __version__


class _CLIHandler(logging.StreamHandler):
    """The handler :func:`main` puts on the ``phsym`` logger (one at a time, on stderr)."""


def _configure_logging(level: int) -> Callable[[], None]:
    """Library modules log to ``logging.getLogger("phsym")``; the command line shows them on
    stderr at ``level`` (WARNING by default, ``-v`` INFO, ``-vv`` DEBUG, ``-q`` ERROR).
    Returns the function that undoes it (``main`` may run inside another program)."""
    log = logging.getLogger("phsym")
    handler = _CLIHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("phsym: %(levelname)s: %(message)s"))
    before = log.level
    log.addHandler(handler)
    log.setLevel(level)

    def restore() -> None:
        log.removeHandler(handler)
        log.setLevel(before)

    return restore


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``phsym`` console script.

    Returns the exit code (see the module docstring). A :class:`~phsym.errors.PHSymError` or an
    ``OSError`` of any subcommand (a refused ``--out``, no C compiler, ...) is reported in one
    message and gives ``3``; any other exception prints its traceback and gives ``4``. Usage
    errors raise ``SystemExit(64)``.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    restore = _configure_logging(logging.ERROR if args.quiet else logging.WARNING - 10 * min(args.verbose, 2))
    try:
        return args.func(args)
    except (PHSymError, OSError) as exc:
        print(f"phsym {args.command}: {exc}", file=sys.stderr)
        return BAD_INPUT
    except Exception:
        traceback.print_exc()
        print(f"phsym {args.command}: internal error (traceback above)", file=sys.stderr)
        return CRASHED
    finally:
        restore()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
