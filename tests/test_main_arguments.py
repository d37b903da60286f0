"""Step sizes and step counts (issue 17): the generated mains refuse a DT or T_FINAL that is not
finite, or a step count that does not fit (no UB in the conversion to long, checked under
UBSan), and exit non-zero with a message; the Python side refuses a dt whose step count would
wrap in a ctypes long, naming dt."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import mass_spring_damper

ROOT = Path(__file__).resolve().parents[1]
needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is needed for UBSan")
UBSAN = (
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-O1",
    "-g",
    "-fsanitize=undefined,float-cast-overflow",
    "-fno-sanitize-recover=all",
)

# (arguments after METHOD, what stderr must say)
BAD = [
    (["inf"], "DT must be finite"),
    (["nan"], "DT must be finite"),
    (["-0.1"], "DT must be finite"),
    (["0"], "DT must be finite"),
    (["abc"], "usage"),
    (["0.1x"], "usage"),
    (["1e-400"], "usage"),  # underflows: not the number written
    (["1e-300"], "steps, more than"),
    (["5.42e-23"], "steps, more than"),
    (["0.001", "1e300"], "steps, more than"),
    (["0.001", "inf"], "T_FINAL finite"),
    (["0.001", "nan"], "T_FINAL finite"),
    (["0.001", "-1"], "T_FINAL finite"),
    (["0.001", "1", "0"], "EVERY >= 1"),
    (["0.001", "1", "x"], "usage"),
    (["0.001", "1", "99999999999999999999999"], "usage"),
    (["0.001", "1", "1", "extra"], "usage"),
]


@pytest.fixture(scope="module")
def system_main(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is needed for UBSan")
    d = tmp_path_factory.mktemp("main")
    gen = ph.generate_c(mass_spring_damper(), d / "src", params=[1, 1, 0.1], x0=[1, 0], t_final=0.1, dt=0.05)
    return ph.compile_c([gen.main, *gen.sources], "msd_main", shared=False, flags=UBSAN, cache_dir=d / "c")


@needs_gcc
@pytest.mark.parametrize(("args", "message"), BAD)
def test_system_main_refuses_bad_arguments(system_main, args, message):
    out = subprocess.run([str(system_main), "rk4", *args], capture_output=True, text=True, timeout=60)
    assert out.returncode == 1, (out.stdout[:200], out.stderr)
    assert message in out.stderr and "runtime error" not in out.stderr
    assert out.stdout == ""  # not even the header


@needs_gcc
def test_system_main_still_runs_good_arguments(system_main):
    out = subprocess.run([str(system_main)], capture_output=True, text=True, check=True, timeout=60)
    assert out.stdout.splitlines()[0] == "t,q,p,H" and len(out.stdout.splitlines()) == 1 + 3
    out = subprocess.run(
        [str(system_main), "implicit", "0.01", "0", "1"], capture_output=True, text=True, check=True
    )
    assert len(out.stdout.splitlines()) == 2  # t_final = 0: the initial row only
    bad = subprocess.run([str(system_main), "euler"], capture_output=True, text=True)
    assert bad.returncode == 1 and "usage" in bad.stderr


@pytest.fixture(scope="module")
def network_main(tmp_path_factory):
    """generated/network as committed, under UBSan (its main exits 2 on bad arguments)."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc is needed for UBSan")
    d = ROOT / "generated" / "network"
    return ph.compile_c(
        [d / "formation_24_main.c", d / "formation_24.c", d / "formation_24_kernels.c"],
        "formation_24_main",
        shared=False,
        flags=UBSAN,
        cache_dir=tmp_path_factory.mktemp("net"),
    )


@needs_gcc
@pytest.mark.parametrize(("args", "message"), [b for b in BAD if len(b[0]) <= 3])
def test_network_main_refuses_bad_arguments(network_main, args, message):
    exe = network_main
    full = args + ["0.001", "1", "1"][len(args) :]
    out = subprocess.run([str(exe), "rk4", *full], input="", capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, (out.stdout[:200], out.stderr)
    assert "bad arguments" in out.stderr and "runtime error" not in out.stderr
    assert out.stdout == ""


@needs_gcc
@pytest.mark.parametrize(
    ("edge", "message"),
    [
        ("1 1", r"edge 1 \(head 1, tail 1\): expected two different nodes in 0..2"),
        ("3 0", r"edge 1 \(head 3, tail 0\): expected two different nodes in 0..2"),
        ("0 -1", r"edge 1 \(head 0, tail -1\)"),
    ],
    ids=["self-loop", "head out of range", "negative tail"],
)
def test_network_main_refuses_a_bad_edge_naming_it(network_main, edge, message):
    """A self-loop or an edge to a node that does not exist in the graph read from stdin is bad
    input (exit 2, the edge named, nothing on stdout): it used to pass the reader and fail in
    the integrator as "integration failed at t = 0 (status 4)", exit 1, after the CSV header
    and the first row were printed."""
    from phsym.models.formation import formation_template

    net = formation_template("24").on(ph.Graph.line(3))
    text = f"3 2\n1 0\n{edge}\n" + " ".join(["1"] * net.n_p) + "\n" + " ".join(["0"] * net.n) + "\n"
    out = subprocess.run(
        [str(network_main), "rk4", "0.001", "0.01", "1"], input=text, capture_output=True, text=True
    )
    assert out.returncode == 2, (out.stdout[:200], out.stderr)
    assert re.search(message, out.stderr) and "runtime error" not in out.stderr
    assert out.stdout == ""


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"dt": float("inf")}, r"dt = inf: expected a finite step size > 0"),
        ({"dt": 0.0}, r"dt = 0.0: expected a finite step size > 0"),
        ({"dt": float("nan")}, r"dt = nan"),
        ({"t_final": 1e300}, r"dt = 0.001, t_final = 1e\+300: more than 1000000000000 steps"),
        ({"dt": 1e-300}, r"dt = 1e-300, t_final = 1.0: more than"),
        ({"t_final": -1.0}, r"t_final = -1.0: expected a finite time >= 0"),
        ({"every": 0}, r"every = 0: expected an integer"),
        ({"every": 1.5}, r"every = 1.5: expected an integer"),
        ({"x0": [float("nan"), 0.0]}, r"x0: values of \['q'\] are not finite"),
    ],
)
def test_generate_c_refuses_defaults_that_c_cannot_take(kw, message, tmp_path):
    with pytest.raises(ph.ExportError, match=message):
        ph.generate_c(mass_spring_damper(), tmp_path, **kw)
    assert not tmp_path.joinpath("mass_spring_damper.h").exists()


def test_generate_c_refuses_defaults_outside_the_declared_domains(tmp_path):
    """The example main checks x0 and the parameters against the declared assumptions at run
    time (exit 1 / 2); generate_c refuses such defaults when it writes them: x0 of a state
    declared positive, a given parameter value, and the placeholder 1.0 of a parameter declared
    negative when no params are given. Nothing is written."""
    import sympy as sp

    q = sp.Symbol("q", positive=True)
    k, a = sp.Symbol("k", positive=True), sp.Symbol("a", negative=True)
    vf = ph.VectorField("decay", (q,), [a * k * q], hamiltonian=q**2 / 2, params=(k, a))
    with pytest.raises(ph.ExportError, match=r"x0: q = -1\.0 violates its assumption positive"):
        ph.generate_c(vf, tmp_path, x0=[-1.0], params=[1.0, -1.0])
    with pytest.raises(ph.ExportError, match=r"params: k = 0\.0 violates its assumption positive"):
        ph.generate_c(vf, tmp_path, x0=[1.0], params=[0.0, -1.0])
    with pytest.raises(
        ph.ExportError,
        match=r"the default value 1\.0 of the example main violates the "
        r"assumptions of \['a'\]; give params",
    ):
        ph.generate_c(vf, tmp_path, x0=[1.0])
    assert not any(tmp_path.iterdir())
    gen = ph.generate_c(vf, tmp_path, x0=[1.0], params=[2.0, -0.5])
    assert gen.header.exists()


@pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler")
def test_step_counts_that_would_wrap_in_ctypes_are_refused_naming_dt(tmp_path):
    msd = mass_spring_damper()
    p = [1.0, 1.0, 0.1]
    with pytest.raises(ValueError, match=r"dt = 5\.42e-23 gives \d+ steps"):
        ph.simulate(msd, [1, 0], [0.0, 0.01], params=p, integrator=ph.CFixedStep("rk4", 5.42e-23, tmp_path))
    for dt in (0.0, float("nan"), float("inf"), -1e-3):
        with pytest.raises(ValueError, match=r"dt = .*: the step size must be finite and positive"):
            ph.simulate(msd, [1, 0], [0.0, 0.01], params=p, integrator=ph.CFixedStep("rk4", dt, tmp_path))
    lib = ph.load(msd, cache_dir=tmp_path)
    with pytest.raises(ph.ExportError, match=r"dt = 0\.001 gives 9223372036854775808 steps"):
        lib.simulate("rk4", 1e-3, 2**63, 1, [1, 0], [0], p)
    with pytest.raises(ph.ExportError, match=r"dt = 0\.001 gives 36893488147419103232 steps per output"):
        lib.simulate("rk4", 1e-3, 0, 2**65, [1, 0], [0], p)
    traj, _, st, done = lib.simulate("rk4", 1e-3, 10, 5, [1, 0], [0], p)
    assert st == 0 and done == 10 and traj.shape == (3, 2) and np.isfinite(traj).all()


@pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler")
def test_network_step_counts_are_checked_too(tmp_path):
    q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    m, k = sp.symbols("m k", positive=True)
    node = ph.NodeKernel((q, p), (a,), [p / m, a], [p / m], hamiltonian=p**2 / (2 * m))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    chain = ph.NetworkTemplate("chain", node, edge, (m, k)).on(ph.Graph.line(3))
    net = ph.load_network(chain, cache_dir=tmp_path)
    with pytest.raises(ph.ExportError, match=r"dt = 1e-30 gives 10000000000000000000000 steps"):
        net.simulate("rk4", 1e-30, 10**22, 1, np.zeros(8), [1.0, 1.0])
    with pytest.raises(ph.ExportError, match=r"dt = inf: the step size must be finite and positive"):
        net.simulate("rk4", float("inf"), 1, 1, np.zeros(8), [1.0, 1.0])
