"""The per-robot controller (issue 15): information pattern, C generation compiled with warnings as
errors, and every step output compared with the symbolic law (24) and the discretised (23)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.controller import (
    ARM_LINUX_TARGET,
    ARM_TARGET,
    CompiledController,
    Controller,
    DiscreteGradient,
    ExactLinear,
    ImplicitEuler,
    cross_compile,
    discrete_update,
    elf_info,
    generate_controller_c,
)
from phsym.models.controller import controller_values, paper_controllers


def _pd():
    q, xc, a, k = sp.symbols("q x_c a k", real=True)
    return Controller(
        "pd", (q,), states=(xc,), law=sp.Matrix([-k * (xc + a * q)]), dynamics={xc: -a * (xc + a * q)},
        params=(a, k),
    )  # fmt: skip


# ---------------------------------------------------------------- refusals name the offending thing


def test_law_20_needs_velocities_and_is_refused():
    with pytest.raises(ph.ModelError, match=r"meas_zdot_x_1 \(a velocity\)"):
        paper_controllers(ph.line_incidence(3), law="20")


def test_non_neighbour_position_refused():
    q1, q3, k = sp.symbols("q_1 q_3 k", real=True)
    with pytest.raises(ph.ModelError, match=r"uses q_3, which it does not measure"):
        Controller("robot_1", (q1,), law=sp.Matrix([-k * (q1 - q3)]), params=(k,))


def test_state_equation_checked_too():
    q, x, v = sp.symbols("q x v", real=True)
    with pytest.raises(ph.ModelError, match=r"uses v \(a velocity\)"):
        Controller("c", (q,), states=(x,), law=sp.Matrix([x]), dynamics={x: v}, velocities={v})


def test_missing_rate_and_bad_names():
    q, x = sp.symbols("q x", real=True)
    with pytest.raises(ph.ModelError, match=r"no rate for the states \['x'\]") as err:
        Controller("my ctrl", (q,), states=(x,), law=sp.Matrix([x]), outputs=("u-1",))
    assert any("controller name 'my ctrl' is not a C identifier" in p for p in err.value.problems)
    assert any("outputs[0] = 'u-1' is not a C identifier" in p for p in err.value.problems)


@pytest.mark.parametrize(
    "bad,why",
    [
        ("int", "is a C keyword"),
        ("real", "clashes with a name of the generated C"),
        ("a*/b", "is not a C identifier"),
        ("1x", "is not a C identifier"),
        ("", "is not a C identifier"),
        ("x y", "is not a C identifier"),
        ("__x", "is reserved in C"),
        ("a__b", r"cannot prefix CasADi function names \(no '__'"),
        ("x" * 64, "is longer than 63 characters"),
    ],
)
def test_names_checked_by_the_shared_validator(tmp_path, bad, why):
    """The controller generator uses phsym.cnames.identifier_problem (one rule for every generator)."""
    q = sp.Symbol("q", real=True)
    with pytest.raises(ph.ModelError, match=f"controller name {re.escape(repr(bad))} {why}"):
        Controller(bad, (q,), law=sp.Matrix([q]))
    with pytest.raises(ph.ModelError, match=f"prefix {re.escape(repr(bad))} {why}"):
        generate_controller_c(Controller("c", (q,), law=sp.Matrix([q])), tmp_path, {}, prefix=bad)


def test_symbols_clashing_with_generated_names_refused(tmp_path):
    dt, x, q = sp.symbols("dt x t_0", real=True)
    c = Controller("c", (dt, q), states=(x,), law=sp.Matrix([x + dt + q]), dynamics={x: -x})
    with pytest.raises(ph.ModelError, match="'dt' clashes with a name of the generated C") as err:
        generate_controller_c(c, tmp_path, {})
    assert any("'t_0' clashes" in p for p in err.value.problems)


def test_missing_parameter_value_named():
    c = _pd()
    a = sp.Symbol("a", real=True)
    with pytest.raises(ph.ModelError, match=r"no number for the parameters \['k'\]"):
        generate_controller_c(c, "unused-dir", {a: 1})


def test_parameter_values_by_name_as_simulate_takes_them(tmp_path):
    """``values`` keyed by parameter names (as :func:`phsym.simulate` takes them) is accepted and
    gives the same C as keyed by symbols: it used to be refused as "no number for the parameters
    ['a', 'k']" although both numbers were given."""
    c = _pd()
    a, k = c.params
    by_name = generate_controller_c(c, tmp_path / "name", {"a": 0.5, "k": 2.0})
    by_symbol = generate_controller_c(c, tmp_path / "symbol", {a: 0.5, k: 2.0})
    assert by_name.source.read_text() == by_symbol.source.read_text()
    gain = sp.Symbol("g", positive=True)
    signed = Controller("p", (sp.Symbol("q", real=True),), law=sp.Matrix([-gain]), params=(gain,))
    with pytest.raises(ph.ModelError, match=r"values: g = -1.0 violates its assumption positive"):
        generate_controller_c(signed, tmp_path / "sign", {"g": -1.0})
    # both keys for one parameter (review 19: the symbol's value was taken silently)
    with pytest.raises(ph.ModelError, match=r"the parameters \['a'\] are given twice"):
        generate_controller_c(c, tmp_path / "twice", {a: 0.5, "a": 0.7, k: 2.0})


def test_exact_linear_needs_diagonal():
    x1, x2, q = sp.symbols("x1 x2 q", real=True)
    c = Controller("c", (q,), states=(x1, x2), law=sp.Matrix([x1]), dynamics={x1: x2, x2: -x1 + q})
    with pytest.raises(ph.ModelError, match=r"ExactLinear needs a diagonal A, found A\[0,1\]"):
        discrete_update(c, ExactLinear(), sp.Symbol("dt"))


def test_nonlinear_state_equation_refused():
    x, q = sp.symbols("x q", real=True)
    c = Controller("c", (q,), states=(x,), law=sp.Matrix([x]), dynamics={x: -(x**3) + q})
    with pytest.raises(ph.ModelError, match=r"rates of \['x'\] are not affine"):
        discrete_update(c, ImplicitEuler(), sp.Symbol("dt"))


# ---------------------------------------------------------------- the paper's controllers


def test_paper_law_is_the_audit_law():
    """The controller's law is formation_truth's law with zbar = -b rel - z*, zd states."""
    from phsym.models import paper

    B = ph.line_incidence(3)
    loop = paper.formation_truth(B, "24")
    c2 = paper_controllers(B)[1]
    rel = sp.symbols("rel_x_2_1 rel_y_2_1 rel_x_2_2 rel_y_2_2", real=True)
    zs = sp.symbols("zstar_x_1 zstar_y_1 zstar_x_2 zstar_y_2", real=True)
    back = {  # robot 2 is the head of edge 1 (b = +1), the tail of edge 2 (b = -1)
        rel[0]: -(sp.Symbol("meas_zbar_x_1", real=True) + zs[0]),
        rel[1]: -(sp.Symbol("meas_zbar_y_1", real=True) + zs[1]),
        rel[2]: sp.Symbol("meas_zbar_x_2", real=True) + zs[2],
        rel[3]: sp.Symbol("meas_zbar_y_2", real=True) + zs[3],
    }
    back.update({sp.Symbol(f"zd_{a}_{j}", real=True): sp.Symbol(f"meas_zd_{a}_{j}", real=True)
                 for a in "xy" for j in (1, 2)})  # fmt: skip
    assert sp.simplify(c2.law.xreplace(back) - loop.laws[2]) == sp.zeros(2, 1)
    assert c2.n_neighbours == 2 and [s.name for s in c2.states] == ["ref_x_2", "ref_y_2"]
    assert not (c2.law.free_symbols & loop.velocity_signals)


@pytest.fixture(scope="module")
def line_c(tmp_path_factory):
    cs = paper_controllers(ph.line_incidence(3))
    gen = generate_controller_c(cs, tmp_path_factory.mktemp("ctrl"), controller_values("line"), prefix="line")
    return cs, gen


def test_generated_api_and_no_forbidden_things(line_c):
    cs, gen = line_c
    src, hdr = gen.source.read_text(), gen.header.read_text()
    for name in ("robot_1", "robot_2", "robot_3"):
        assert f"void line_{name}_init(line_state *s);" in hdr
        assert f"int line_{name}_step(line_state *s, const line_measurement *m, real dt," in hdr
    assert "#define LINE_MAX_NEIGHBOURS 2" in hdr
    assert "measurement.nb[1] = (rel_x_2_2, rel_y_2_2)" in hdr
    includes = {ln for ln in (src + hdr).splitlines() if ln.startswith("#include")}
    assert includes == {'#include "line.h"', "#include <math.h>", "#include <stddef.h>"}
    for bad in ("malloc", "printf", "static ", "stdio", "M_PI"):
        assert bad not in src
    assert "sinf(" in src and "sin(" in src  # float and double bodies


def _random_inputs(c, rng):
    own = [rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.5, 2.5)]
    nb = [[rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)] for _ in range(c.n_neighbours)]
    return own, nb


@pytest.mark.parametrize("method", [ImplicitEuler(), DiscreteGradient(), ExactLinear()], ids=lambda m: m.name)
def test_step_matches_symbolic_law(line_c, tmp_path, method):
    cs, _ = line_c
    values = controller_values("line")
    gen = generate_controller_c(cs, tmp_path, values, prefix="line", method=method)
    lib = CompiledController(gen)
    rng = np.random.default_rng(15)
    dt = sp.Symbol("dt", positive=True)
    for c in cs:
        nxt = discrete_update(c, method, dt)
        s = lib.init(c.name)
        x = None
        for _ in range(5):
            own, nb = _random_inputs(c, rng)
            h = float(rng.uniform(1e-3, 0.05))
            flat_m = own + [v for slot in nb for v in slot]
            if x is None:  # first step: reference from the measured position, z^d = 0
                x = [own[0], own[1]] + [0.0] * (len(c.all_states) - 2)
            status, u = lib.step(c.name, s, own, nb, h)
            assert status == 0
            u_sym, _ = c.evaluate(values, flat_m, x)
            np.testing.assert_allclose(u, u_sym, rtol=1e-12, atol=1e-12)
            sub = (
                dict(values)
                | dict(zip(c.all_measurements, flat_m, strict=True))
                | dict(zip(c.all_states, x, strict=True))
            )
            sub[dt] = h
            x = [float(sp.N(e.xreplace(sub), 20)) for e in nxt]
            got = lib.state_values(c.name, s)[: len(c.states)]
            got += [float(s.nb[j][k]) for j in range(c.n_neighbours) for k in range(2)]
            np.testing.assert_allclose(got, x, rtol=1e-12, atol=1e-12)


def test_float_build_close_to_double(line_c):
    cs, gen = line_c
    ld, lf = CompiledController(gen), CompiledController(gen, real="float")
    rng = np.random.default_rng(3)
    c = cs[1]
    sd, sf = ld.init(c.name), lf.init(c.name)
    for _ in range(20):
        own, nb = _random_inputs(c, rng)
        _, ud = ld.step(c.name, sd, own, nb, 0.01)
        _, uf = lf.step(c.name, sf, own, nb, 0.01)
        np.testing.assert_allclose(uf, ud, rtol=1e-4, atol=1e-4)


def test_status_codes(line_c):
    cs, gen = line_c
    lib = CompiledController(gen)
    s = lib.init("robot_1")
    assert lib.step("robot_1", s, [0, 0, 1.5], [[0.4, 0]], 0.0)[0] == ph.controller.STATUS_CODES["BAD_DT"]
    bad = lib.step("robot_1", s, [float("nan"), 0, 1.5], [[0.4, 0]], 0.01)[0]
    assert bad == ph.controller.STATUS_CODES["BAD_MEASUREMENT"]
    assert s.started == 0  # refused steps leave the state alone
    assert lib.step("robot_1", s, [0, 0, 1.5], [[0.4, 0]], 0.01)[0] == 0 and s.started == 1


# ---------------------------------------------------------------- Cortex-M4F and qemu-arm

try:
    import ziglang  # noqa: F401

    HAVE_ZIG = True
except ImportError:  # pragma: no cover
    HAVE_ZIG = False
needs_zig = pytest.mark.skipif(not HAVE_ZIG and not os.environ.get("CI"), reason="ziglang not installed")


M4 = ("-target", "thumb-linux-musleabihf", "-mcpu=cortex_m4")  # as in the issue: no FPU in zig's model


@needs_zig
@pytest.mark.parametrize("target", [M4, ARM_TARGET], ids=["cortex_m4", "cortex_m4+fpv4"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_cross_compile_cortex_m4(line_c, tmp_path, real, target):
    _, gen = line_c
    obj = cross_compile([gen.source], tmp_path / f"line_{real}.o", real=real, target=target)
    info = elf_info(obj)
    assert info.machine == 40 and info.bits == 32  # EM_ARM
    sizes = {k: info.size(k) for k in (".text", ".data", ".bss")}
    print(f"Cortex-M4F {real}: {sizes}")
    assert sizes[".data"] == 0 and sizes[".bss"] == 0  # no globals
    assert 0 < sizes[".text"] < 16384
    if shutil.which("readelf"):
        out = subprocess.run(["readelf", "-h", "-A", "-s", str(obj)], capture_output=True, text=True).stdout
        assert "ARM" in out and "Thumb-2" in out and "VFP registers" in out
        if target == ARM_TARGET and real == "float":  # single precision on the FPU, no soft-float calls
            assert "Tag_FP_arch" in out and "__aeabi_f" not in out and "__aeabi_d" not in out


ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "tests" / "data" / "sil_line_records.txt"


def _recorded():
    """The measurement sequence of a SIL run of the line (tests/data/sil_line_records.txt, from
    phsym.models.sil.record_line): the driver's input rows and the outputs the ctypes build gave."""
    table = np.loadtxt(RECORDS, comments="#")
    rows = [(int(r[0]), float(r[1]), [float(v) for v in r[2:9]]) for r in table]
    return rows, table[:, 9:]


def _run(cmd, rows):
    text = "".join(f"{k} {dt!r} " + " ".join(repr(v) for v in vals) + "\n" for k, dt, vals in rows)
    res = subprocess.run(cmd, input=text, capture_output=True, text=True, timeout=300, check=True)
    return np.array([[float(v) for v in ln.split()] for ln in res.stdout.splitlines()])


QEMU = shutil.which("qemu-arm")


@needs_zig
@pytest.mark.skipif(QEMU is None and not os.environ.get("CI"), reason="qemu-arm not installed (not in CI)")
@pytest.mark.parametrize("real,tol,tol_recorded", [("double", 1e-12, 1e-12), ("float", 1e-6, 1e-5)])
def test_arm_build_under_qemu_matches_native(line_c, tmp_path, real, tol, tol_recorded):
    """On the recorded SIL measurements: ARM (qemu-arm) = native build (double to 1e-12; float to
    1e-6, measured 3e-8: libm and contraction differ), and both = the recorded SIL outputs of the
    double ctypes build (double to 1e-12, measured 6e-17; float to 1e-5, measured 2.6e-7 after
    the 100 steps of each robot, outputs of order 0.1-1)."""
    assert QEMU is not None, "qemu-arm is required in CI (.ci/run installs qemu-user)"
    _, gen = line_c
    flags = (*ph.STRICT_FLAGS, "-lm") + (("-DPHSYM_REAL_FLOAT",) if real == "float" else ())
    native = ph.compile_c([gen.main, gen.source, gen.header], f"line_main_{real}", shared=False, flags=flags)
    arm = cross_compile([gen.main, gen.source], tmp_path / "line_arm", target=ARM_LINUX_TARGET, real=real,
                        link=True)  # fmt: skip
    assert elf_info(arm).machine == 40
    rows, recorded = _recorded()
    assert len(rows) == 300 and len({r[0] for r in rows}) == 3  # 1 s at 100 Hz, three robots
    a, b = _run([str(native)], rows), _run([QEMU, str(arm)], rows)
    assert a.shape == (len(rows), 3) and np.all(a[:, 0] == 0) and np.all(b[:, 0] == 0)
    assert np.all(recorded[:, 0] == 0)
    np.testing.assert_allclose(b, a, rtol=0, atol=tol)
    np.testing.assert_allclose(b[:, 1:], recorded[:, 1:], rtol=0, atol=tol_recorded)
    np.testing.assert_allclose(a[:, 1:], recorded[:, 1:], rtol=0, atol=tol_recorded)
    if real == "double":  # the same IEEE doubles: the ARM build agrees far below the tolerance
        assert np.max(np.abs(b[:, 1:] - recorded[:, 1:])) < 1e-12
    else:  # and single precision really is in use (the float build is not the double one)
        assert np.max(np.abs(b[:, 1:] - recorded[:, 1:])) > 1e-9


@needs_zig
@pytest.mark.slow
@pytest.mark.skipif(QEMU is None and not os.environ.get("CI"), reason="qemu-arm not installed (not in CI)")
def test_m4_instruction_count_of_benchmarks(tmp_path):
    """benchmarks/controller.py's count of the instructions one step executes on the Cortex-M4F
    (qemu-arm -singlestep -d exec): the step's own instructions are of the order of its code size
    (straight-line code: every instruction about once), and the float step executes fewer than
    the double one, which runs the soft-float routines."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_controller", ROOT / "benchmarks" / "controller.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    f = bench.m4_instructions("robot_2", "float", tmp_path)
    d = bench.m4_instructions("robot_2", "double", tmp_path)
    text = elf_info(cross_compile([ROOT / "generated/controller/line/line_controller.c"], tmp_path / "f.o",
                                  real="float")).size(".text")  # fmt: skip
    assert 0.1 * text / 4 < f["in_step_itself"] < text / 2  # 2- and 4-byte Thumb-2 instructions
    assert f["instructions_per_step"] > f["in_step_itself"] and "line_controller_robot_2_step" in f["largest"]
    assert d["instructions_per_step"] > 2 * f["instructions_per_step"]
    assert any("f64" in k or "__aeabi_d" in k for k in d["largest"])  # soft-float double


def test_cli_generate_controller(tmp_path, capsys):
    from phsym.cli import main

    assert main(["generate", "line", "--controller", "--no-build", "--out", str(tmp_path / "c")]) == 0
    d = tmp_path / "c" / "line"
    assert {p.name for p in d.iterdir()} == {
        "line_controller.c", "line_controller.h", "line_controller_main.c", "BUILD.md"
    }  # fmt: skip
    assert "line_controller_robot_1_step(&state, m, dt, u)" in (d / "BUILD.md").read_text()
    assert main(["generate", "ring_N", "--controller", "--out", str(tmp_path / "d")]) == 3
    assert "--controller: scenario 'ring_N'" in capsys.readouterr().err
