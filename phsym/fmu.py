"""Export to an FMU (FMI 2.0): co-simulation with phsym's own generated C and fixed-step
integrator inside, or model exchange with the generated vector field.

An FMU is a zip archive holding ``modelDescription.xml``, the C sources (``sources/``: the
CasADi kernels, phsym's integrators or network loops, the FMI glue of ``phsym/c/fmu.c.in``
and the FMI 2.0 headers, BSD-2, with their licence) and a shared library for this platform
(``binaries/linux64/<model identifier>.so``) built by :func:`phsym.build.compile_c` with
warnings as errors (a failed build raises :class:`~phsym.CompileError` with the compiler's
output; a build is reused only from the content-addressed cache).

Variables (all ``Real``, value references in this order):

- one parameter per model parameter (``causality="parameter"``, ``variability="fixed"``,
  start = the value given), and ``dt``, the integrator's step (co-simulation);
- the states (``causality="local"``, ``initial="exact"``: their start values are settable
  before initialisation ends);
- the port inputs (``causality="input"``, start 0 or ``inputs=``);
- the outputs: ``H`` (the Hamiltonian), the port outputs ``y_<port>`` (``y_<port>_<k>`` for a
  port of dimension k > 1), ``y = g(x)^T grad H(x)``, and with the discrete gradient
  ``E_dissipated`` and ``E_supplied``, the sums of the discrete energy terms, so that
  ``H(t) - H(0) = E_supplied - E_dissipated`` holds up to the Newton tolerance of the steps
  (round-off for moderate states; see :class:`phsym.CFixedStep`);
- model exchange: ``der(<state>)``.

Co-simulation: ``fmi2DoStep`` divides a communication step ``h`` into ``ceil(h / dt)`` equal
steps (``dt`` itself when ``h`` is a multiple of ``dt``), holding the inputs over ``h``; a
failed step (Newton, a non-finite state) is an ``fmi2Error`` whose logged message names the
time and the reason. Start values are checked when initialisation ends (finite, ``dt > 0``,
and each parameter's and each state's declared assumption, e.g. a positive mass, a positive
volume), naming the variable.

The names must be identifiers (``[A-Za-z_][A-Za-z0-9_]*``), the same in every importing
tool, and distinct from the names the export adds (``dt``, ``H``, ...).
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from string import Template
from xml.etree import ElementTree as ET

import numpy as np

from . import _sym
from .build import STRICT_FLAGS, compile_c
from .casadi_export import ExportError, c_prefix, check_assumptions, param_vector
from .cnames import c_comment, c_string
from .codegen import METHODS, GeneratedC, _values, generate_c
from .control import output_names
from .errors import PHSymTypeError
from .networks.binding import _NET_METHODS
from .system import PHSystem
from .templated import GeneratedNetworkC, Network, generate_network_c
from .vector_field import VectorField

__all__ = ["FMU_KINDS", "FMUExport", "FMUVariable", "export_fmu"]

FMU_KINDS = ("cs", "me")
_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
# a fixed time stamp: the archive is a function of its contents
_ZIP_TIME = (2020, 1, 1, 0, 0, 0)
_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h", "LICENSE.txt")


@dataclass(frozen=True)
class FMUVariable:
    """One ``ScalarVariable`` of the model description."""

    name: str
    value_reference: int
    causality: str
    variability: str
    initial: str | None
    start: float | None
    description: str
    derivative: int | None = None  # 1-based index of the state (model exchange derivatives)


@dataclass(frozen=True)
class FMUExport:
    """What :func:`export_fmu` wrote."""

    path: Path
    kind: str
    model_identifier: str
    guid: str
    method: str | None
    dt: float | None
    variables: tuple[FMUVariable, ...]

    def variable(self, name: str) -> FMUVariable:
        """The variable called ``name``."""
        for v in self.variables:
            if v.name == name:
                return v
        raise ExportError(f"no variable {name!r} in {self.path.name}")


def _check_path(path: str | Path) -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise PHSymTypeError(f"path: expected a str or Path, found {type(path).__name__}")
    p = Path(path)
    if p.suffix != ".fmu":
        raise ExportError(f"path {str(p)!r}: an FMU file name ends in '.fmu'")
    if p.is_dir():
        raise ExportError(f"path {str(p)!r} is a directory: expected a file name ending in '.fmu'")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ExportError(f"path {str(p)!r}: the directory {str(parent)!r} does not exist")
    try:  # the real test of writability (permission bits do not bind root; read-only file systems)
        fd, probe = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".probe", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ExportError(f"path {str(p)!r}: cannot write in {str(parent)!r} ({exc.strerror})") from None
    if p.exists() and not os.access(p, os.W_OK):
        raise ExportError(f"path {str(p)!r}: the existing file is not writable")
    return p


def _platform() -> str:
    if sys.platform.startswith("linux") and sys.maxsize > 2**32:
        return "linux64"
    raise ExportError(
        f"export_fmu builds binaries for linux64 only (this is {sys.platform}); "
        "pass binary=False to ship the sources alone"
    )


def export_fmu(
    model: PHSystem | VectorField | Network,
    path: str | Path,
    kind: str = "cs",
    *,
    params: Mapping | Sequence[float] | None = None,
    x0: Mapping | Sequence[float] | np.ndarray | None = None,
    inputs: Sequence[float] | None = None,
    method: str | None = None,
    dt: float = 1e-3,
    prefix: str | None = None,
    binary: bool = True,
    compiler: str | None = None,
    cache_dir: Path | None = None,
) -> FMUExport:
    """Write ``model`` as an FMI 2.0 FMU to ``path``.

    Parameters
    ----------
    model : PHSystem, VectorField or Network (a templated network closed loop)
    path : the ``.fmu`` file to write (replaced atomically if it exists)
    kind : ``"cs"`` (co-simulation, phsym's fixed-step integrator inside) or ``"me"``
        (model exchange: the importer integrates ``der(x)``)
    params : start values of the parameters (mapping name or symbol -> value, or a sequence
        in ``model.params`` order); every parameter needs one
    x0 : start values of the states (zero by default); given, they must lie in the states' declared
        domains (the FMU checks the values the importer sets when initialisation ends)
    inputs : start values of the port inputs (zero by default)
    method : co-simulation only: ``"implicit"`` (SDIRK3, the default), ``"rk4"``,
        ``"discrete_gradient"`` (pH systems; adds ``E_dissipated`` and ``E_supplied``) or,
        for networks, ``"rosenbrock"``
    dt : co-simulation only: the start value of the step parameter ``dt``
    prefix : the model identifier (a C identifier; default: from the model's name)
    binary : build ``binaries/linux64/<identifier>.so`` (else ship only the sources)
    compiler, cache_dir : passed to :func:`phsym.build.compile_c`

    Returns
    -------
    FMUExport

    Raises
    ------
    ExportError
        Unknown ``kind`` or ``method``, names that are not identifiers or that collide,
        missing or unknown parameters, a path that is not a writable ``.fmu`` file name.
    CompileError
        The C does not compile (with the compiler's message).

    Examples
    --------
    >>> import tempfile, zipfile
    >>> from phsym.models.components import mass_spring_damper
    >>> d = tempfile.mkdtemp()
    >>> fmu = export_fmu(mass_spring_damper(), f"{d}/msd.fmu", params={"m": 1, "k": 1, "c": 0.1})
    >>> [v.name for v in fmu.variables]
    ['m', 'k', 'c', 'dt', 'q', 'p', 'u_force', 'H', 'y_force']
    >>> sorted(zipfile.ZipFile(fmu.path).namelist())[:2]
    ['binaries/linux64/mass_spring_damper.so', 'modelDescription.xml']
    """
    problems: list[str] = []
    if kind not in FMU_KINDS:
        raise ExportError(f"kind {kind!r}: expected one of {list(FMU_KINDS)} (co-simulation, model exchange)")
    if not isinstance(model, (PHSystem, VectorField, Network)):
        raise PHSymTypeError(
            f"model: expected a PHSystem, VectorField or templated Network, found {type(model).__name__}"
        )
    net = model if isinstance(model, Network) else None
    if net is not None and net.template.input_symbols:
        names = [u.name for u in net.template.input_symbols]
        raise ExportError(
            f"model: network {net.name!r} has external node inputs {names}; "
            "an FMU of a network takes none yet (terminate the ports, or simulate with phsym.simulate)"
        )
    sv = None if isinstance(model, Network) else model  # the PHSystem / VectorField case
    is_net = net is not None
    methods = _NET_METHODS if is_net else METHODS
    if kind == "me":
        if method is not None:
            raise ExportError(f"method {method!r}: a model-exchange FMU has no integrator (the importer's)")
    else:
        method = "implicit" if method is None else method
        if method not in methods:
            raise ExportError(f"method {method!r}: expected one of {sorted(methods)}")
        if method == "discrete_gradient" and not isinstance(model, PHSystem):
            raise ExportError(f"method 'discrete_gradient' needs a pH system; {model.name!r} is not one")
        if not (math.isfinite(float(dt)) and float(dt) > 0):
            raise ExportError(f"dt = {dt!r}: expected a finite step size > 0")
    out = _check_path(path)
    plat = _platform() if binary else None
    ident = c_prefix(model.name, prefix)

    if net is not None:
        state_syms, param_syms = list(net.states), list(net.run_params)
    elif sv is not None:
        state_syms, param_syms = list(sv.states), list(sv.params)
    state_names = [s.name for s in state_syms]
    param_names = [s.name for s in param_syms]
    input_names = [s.name for s in model.inputs]
    y_names = [] if is_net or not isinstance(model, PHSystem) else output_names(model)
    has_h = sv is None or isinstance(sv, PHSystem) or sv.hamiltonian is not None
    has_energy = method == "discrete_gradient"
    for label, names in (("parameter", param_names), ("state", state_names), ("input", input_names)):
        bad = [n for n in names if not _IDENT.fullmatch(n)]
        if bad:
            problems.append(f"{label} names {bad} are not identifiers ([A-Za-z_][A-Za-z0-9_]*)")
    added = [
        *(["dt"] if kind == "cs" else []),
        *(["H"] if has_h else []),
        *y_names,
        *(["E_dissipated", "E_supplied"] if has_energy else []),
        *([f"der({s})" for s in state_names] if kind == "me" else []),
    ]
    every = param_names + state_names + input_names + added
    dup = sorted({n for n in every if every.count(n) > 1})
    if dup:
        problems.append(f"names {dup} are used twice (the FMU adds {added}): rename the symbols")
    if problems:
        raise ExportError(problems, context=f"export_fmu of {model.name!r}")

    if net is not None:
        pv = [float(v) for v in net.param_vector(params)]
    elif sv is not None:
        pv = param_vector(sv, params)
    check_assumptions(param_syms, pv)
    xv = _values("x0", x0, state_names)
    if x0 is not None:  # the default (zeros) is checked by the FMU, when the importer has set its own
        check_assumptions(state_syms, xv, "x0")
    uv = _values("inputs", inputs, input_names)

    variables: list[FMUVariable] = []

    def add(name, causality, variability, initial, start, description, derivative=None):
        variables.append(
            FMUVariable(name, len(variables), causality, variability, initial, start, description, derivative)
        )

    for s, v in zip(param_names, pv, strict=True):
        add(s, "parameter", "fixed", "exact", v, f"parameter {s}")
    if kind == "cs":
        add("dt", "parameter", "fixed", "exact", float(dt), f"step of the fixed-step integrator {method}")
    vr_x = len(variables)
    for s, v in zip(state_names, xv, strict=True):
        add(s, "local", "continuous", "exact", v, f"state {s}")
    vr_u = len(variables)
    for s, v in zip(input_names, uv, strict=True):
        add(s, "input", "continuous", None, v, f"port input {s}")
    vr_h = len(variables)
    if has_h:
        add("H", "output", "continuous", "calculated", None, "the Hamiltonian H(x)")
    vr_y = len(variables)
    for s in y_names:
        add(s, "output", "continuous", "calculated", None, f"port output {s} = g^T grad H")
    vr_ed = len(variables)
    if has_energy:
        add(
            "E_dissipated", "output", "continuous", "calculated", None, "sum of dt dgH^T R dgH over the steps"
        )
        add(
            "E_supplied", "output", "continuous", "calculated", None, "sum of dt (g^T dgH)^T u over the steps"
        )
    vr_es = vr_ed + 1 if has_energy else vr_ed
    vr_dx = len(variables)
    if kind == "me":
        for i, s in enumerate(state_names):
            add(
                f"der({s})",
                "local",
                "continuous",
                "calculated",
                None,
                f"time derivative of {s}",
                vr_x + i + 1,
            )

    with tempfile.TemporaryDirectory(prefix="phsym-fmu-") as tmpname:
        tmp = Path(tmpname)
        src = tmp / "sources"
        gen: GeneratedNetworkC | GeneratedC
        if net is not None:
            gen = generate_network_c(net.template, src, prefix=ident)
        elif sv is not None:
            gen = generate_c(sv, src, prefix=ident, params=pv, x0=xv, inputs=uv)
        gen.main.unlink()  # the example main is not part of the FMU
        g = None if net is None else net.graph
        adapter_subs = {
            "ident": ident,
            "name": c_comment(model.name),
            "nx": len(state_names),
            "nu": len(input_names),
            "ny": len(y_names),
            "n_nodes": g.n_nodes if g else 0,
            "n_edges": g.n_edges if g else 0,
            "ne_or1": max(1, g.n_edges) if g else 1,
            "head": ", ".join(map(str, g.head)) if g and g.n_edges else "0",
            "tail": ", ".join(map(str, g.tail)) if g and g.n_edges else "0",
            "nn_or1": max(1, g.n_nodes) if g else 1,
            "node_type": ", ".join(map(str, net.node_type)) if net is not None and g else "0",
            "edge_type": ", ".join(map(str, net.edge_type)) if net is not None and g and g.n_edges else "0",
        }
        adapter = _template("fmu_network.c.in" if is_net else "fmu_system.c.in", adapter_subs)

        def fmt(vals):
            return ", ".join(repr(float(v)) for v in vals) if len(vals) else "0.0"

        kinds = "model exchange" if kind == "me" else "co-simulation"
        subs = {
            **adapter_subs,
            "adapter": adapter,
            "kinds": kinds,
            "version": c_comment(_version()),
            "method_name": c_comment(method or "none (model exchange)"),
            "method": methods[method] if method else 0,
            "np": len(param_names),
            "nx_or1": max(1, len(state_names)),
            "nu_or1": max(1, len(input_names)),
            "np_or1": max(1, len(param_names)),
            "ny_or1": max(1, len(y_names)),
            "has_h": int(has_h),
            "has_energy": int(has_energy),
            "has_dt": int(kind == "cs"),
            "vr_p": 0,
            "vr_dt": len(param_names),
            "vr_x": vr_x,
            "vr_u": vr_u,
            "vr_h": vr_h,
            "vr_y": vr_y,
            "vr_ed": vr_ed,
            "vr_es": vr_es,
            "vr_dx": vr_dx,
            "vr_end": len(variables),
            "x0": fmt(xv),
            "u0": fmt(uv),
            "p0": fmt(pv),
            "dt": repr(float(dt)),
            "p_assume": ", ".join(str(_sym.assumption_bits(s)) for s in param_syms) or "0",
            "x_assume": ", ".join(str(_sym.assumption_bits(s)) for s in state_syms) or "0",
            "domain_check": _sym.c_domain_check(),
            "p_names": ", ".join(c_string(s) for s in param_names) if param_names else "0",
            "vr_names": ", ".join(c_string(v.name) for v in variables),
            "types": "fmuType == fmi2ModelExchange" if kind == "me" else "fmuType == fmi2CoSimulation",
        }
        glue = src / f"{ident}_fmu.c"
        sources = [glue, *gen.sources]
        for h in _HEADERS:
            (src / h).write_bytes(resources.files("phsym").joinpath("c", "fmi2", h).read_bytes())
        # the GUID is a hash of everything the FMU describes and runs
        digest = hashlib.sha256()
        for f in sorted(src.iterdir()):
            digest.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
        digest.update(_template("fmu.c.in", {**subs, "guid": ""}).encode())
        digest.update(repr((kind, method, [v for v in variables])).encode())
        guid = "{" + str(uuid.UUID(bytes=digest.digest()[:16])) + "}"
        glue.write_text(_template("fmu.c.in", {**subs, "guid": guid}))
        xml = _model_description(model.name, ident, guid, kind, variables, [s.name for s in sources], method)
        files: dict[str, bytes] = {"modelDescription.xml": xml}
        for f in sorted(src.iterdir()):
            files[f"sources/{f.name}"] = f.read_bytes()
        if plat is not None:
            lib = compile_c(
                sources, f"{ident}_fmu", flags=STRICT_FLAGS, compiler=compiler, cache_dir=cache_dir
            )
            files[f"binaries/{plat}/{ident}.so"] = lib.read_bytes()
        _write_zip(out, files)
    return FMUExport(
        path=out,
        kind=kind,
        model_identifier=ident,
        guid=guid,
        method=method,
        dt=float(dt) if kind == "cs" else None,
        variables=tuple(variables),
    )


def _template(name: str, subs: Mapping) -> str:
    return Template(resources.files("phsym").joinpath("c", name).read_text()).substitute(subs)


def _xml_text(text: str) -> str:
    """``text`` with the characters XML 1.0 cannot hold (control characters, lone surrogates,
    U+FFFE/U+FFFF) as Python-style escapes (``\\x01``, ``\\ud800``): ElementTree escapes markup
    but writes these as they are, which makes the model description not well-formed (or not
    encodable)."""

    def ok(c: int) -> bool:
        return c in (0x9, 0xA, 0xD) or 0x20 <= c <= 0xD7FF or 0xE000 <= c <= 0xFFFD or c >= 0x10000

    return "".join(
        ch if ok(ord(ch)) else (f"\\x{ord(ch):02x}" if ord(ch) < 0x100 else f"\\u{ord(ch):04x}")
        for ch in text
    )


def _model_description(
    name: str,
    ident: str,
    guid: str,
    kind: str,
    variables: Sequence[FMUVariable],
    sources: Sequence[str],
    method: str | None,
) -> bytes:
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": _xml_text(name),
            "guid": guid,
            "description": _xml_text(f"phsym export of {name!r}")
            + (f" (co-simulation, fixed-step {method})" if kind == "cs" else " (model exchange)"),
            "generationTool": f"phsym {_version()}",
            "variableNamingConvention": "flat",
            "numberOfEventIndicators": "0",
        },
    )
    attrs = {"modelIdentifier": ident, "canNotUseMemoryManagementFunctions": "false"}
    if kind == "cs":
        attrs["canHandleVariableCommunicationStepSize"] = "true"
    top = ET.SubElement(root, "CoSimulation" if kind == "cs" else "ModelExchange", attrs)
    files = ET.SubElement(top, "SourceFiles")
    for s in sources:
        ET.SubElement(files, "File", {"name": s})
    cats = ET.SubElement(root, "LogCategories")
    ET.SubElement(cats, "Category", {"name": "logStatusError", "description": "errors"})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0"})
    mv = ET.SubElement(root, "ModelVariables")
    for v in variables:
        a = {
            "name": v.name,
            "valueReference": str(v.value_reference),
            "description": v.description,
            "causality": v.causality,
            "variability": v.variability,
        }
        if v.initial is not None:
            a["initial"] = v.initial
        sv = ET.SubElement(mv, "ScalarVariable", a)
        r = {}
        if v.start is not None:
            r["start"] = repr(float(v.start))
        if v.derivative is not None:
            r["derivative"] = str(v.derivative)
        ET.SubElement(sv, "Real", r)
    ms = ET.SubElement(root, "ModelStructure")
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    outs = [v for v in variables if v.causality == "output"]
    ders = [v for v in variables if v.derivative is not None]
    if outs:
        o = ET.SubElement(ms, "Outputs")
        for v in outs:
            ET.SubElement(o, "Unknown", {"index": str(index[v.name])})
    if ders:
        d = ET.SubElement(ms, "Derivatives")
        for v in ders:
            ET.SubElement(d, "Unknown", {"index": str(index[v.name])})
    init = sorted({index[v.name] for v in [*outs, *ders]})
    if init:
        iu = ET.SubElement(ms, "InitialUnknowns")
        for i in init:
            ET.SubElement(iu, "Unknown", {"index": str(i)})
    ET.indent(root)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
    ).encode()


def _write_zip(out: Path, files: Mapping[str, bytes]) -> None:
    """The archive, written beside ``out`` and moved into place (an old file stays until then)."""
    fd, tmpname = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    try:
        with os.fdopen(fd, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as zf:
            for name, data in files.items():
                info = zipfile.ZipInfo(name, _ZIP_TIME)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                zf.writestr(info, data)
        os.chmod(tmpname, 0o644)
        os.replace(tmpname, out)
    except BaseException:
        Path(tmpname).unlink(missing_ok=True)
        raise


def _version() -> str:
    from . import __version__

    return __version__
