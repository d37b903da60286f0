"""FMU export (issue 16, "FMI"): FMI 2.0 co-simulation and model-exchange FMUs checked by FMPy.

References: ``ph.simulate`` on the same model (CVODES at tight tolerances, or the same
generated C fixed-step integrator), the README's mass-spring-damper and the Section IV line
loop (``formation_template()`` on a line of 3 robots, Table I values, the scenario's initial
state). Tolerances:

- the co-simulation FMU against ``ph.simulate`` with the same fixed-step integrator: 1e-12
  (the same generated C takes the same steps; measured 0);
- the co-simulation FMU with SDIRK3 at dt = 1e-3 against CVODES (rtol 1e-12): 1e-6, the
  issue's bar; SDIRK3's global error is O(dt^3) (measured 7e-10 on the line loop);
- the model-exchange FMU under FMPy's CVode (relative tolerance 1e-10) against CVODES: 1e-6;
- the discrete gradient's energy balance H(t) - H(0) = E_supplied - E_dissipated: 1e-12
  absolute on H ~ 0.5 (round-off over 10,000 steps; measured 3e-15).
"""

from __future__ import annotations

import os
import shutil
import zipfile

import fmpy  # in the test extra: a missing FMPy fails these tests rather than skipping them
import numpy as np
import pytest
import sympy as sp
from fmpy.validation import validate_fmu

import phsym as ph
from phsym.models import section_iv
from phsym.models.components import mass_spring_damper
from phsym.models.formation import formation_template

pytestmark = pytest.mark.skipif(
    shutil.which("gcc") is None and shutil.which("cc") is None, reason="no C compiler on this machine"
)

VALS = {"m": 1.0, "k": 1.0, "c": 0.1}
TIGHT = ph.Cvodes(rtol=1e-12, atol=1e-14)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("fmu-build-cache")


@pytest.fixture(scope="module")
def line():
    """The Section IV line loop: the templated law (24) on a line of 3, Table I, x0 of the scenario."""
    net = formation_template().on(ph.Graph.line(3))
    sc = section_iv.scenario("line")
    names = [s.name for s in sc.system.states]
    x0 = np.array(sc.x0)[[names.index(n) for n in net.state_names]]
    vals = {s.name: float(v) for s, v in section_iv.table_values().items()}
    return net, x0, {k: v for k, v in vals.items() if k in {s.name for s in net.params}}


def _states(res, names) -> np.ndarray:
    return np.column_stack([res[n] for n in names])


def test_cs_msd_valid_and_matches_simulate(tmp_path, cache):
    msd = mass_spring_damper()
    fmu = ph.export_fmu(msd, tmp_path / "msd.fmu", params=VALS, x0=[1, 0], cache_dir=cache)
    assert validate_fmu(str(fmu.path)) == []
    assert fmu.kind == "cs" and fmu.method == "implicit" and fmu.dt == 1e-3
    t = np.linspace(0, 10, 101)
    res = fmpy.simulate_fmu(
        str(fmu.path), stop_time=10, output_interval=0.1, output=["q", "p", "H", "y_force"]
    )
    assert np.abs(res["time"] - t).max() < 1e-12
    same = ph.simulate(
        msd, [1, 0], t, params=VALS, integrator=ph.CFixedStep("implicit", 1e-3, cache_dir=cache)
    )
    assert np.abs(_states(res, ["q", "p"]) - same.x).max() < 1e-12
    assert np.abs(res["H"] - same.H).max() < 1e-12
    assert np.abs(res["y_force"] - same.outputs["force"][:, 0]).max() < 1e-12
    ref = ph.simulate(msd, [1, 0], t, params=VALS, integrator=TIGHT)
    assert np.abs(_states(res, ["q", "p"]) - ref.x).max() < 1e-6
    assert np.abs(res["y_force"] - ref.outputs["force"][:, 0]).max() < 1e-6


def test_cs_start_values_and_inputs(tmp_path, cache):
    """States' and parameters' start values set by the importer, a constant port input."""
    msd = mass_spring_damper()
    fmu = ph.export_fmu(msd, tmp_path / "msd.fmu", params=VALS, inputs=[0.5], cache_dir=cache)
    assert fmu.variable("u_force").start == 0.5 and fmu.variable("q").initial == "exact"
    res = fmpy.simulate_fmu(
        str(fmu.path), stop_time=2, output_interval=0.05, start_values={"q": 2.0, "k": 3.0}, output=["q", "p"]
    )
    t = np.linspace(0, 2, 41)
    vals = {**VALS, "k": 3.0}
    same = ph.simulate(
        msd, [2, 0], t, params=vals, inputs=[0.5], integrator=ph.CFixedStep("implicit", 1e-3, cache_dir=cache)
    )
    assert np.abs(_states(res, ["q", "p"]) - same.x).max() < 1e-12


def test_cs_discrete_gradient_energy_balance(tmp_path, cache):
    """The discrete gradient inside the FMU: H(t) - H(0) = E_supplied - E_dissipated at
    round-off, with a time-varying input from FMPy (held over each communication step)."""
    msd = mass_spring_damper()
    fmu = ph.export_fmu(
        msd, tmp_path / "dg.fmu", params=VALS, x0=[1, 0], method="discrete_gradient", cache_dir=cache
    )
    assert validate_fmu(str(fmu.path)) == []
    sig = np.array([(0.0, 0.0), (5.0, 1.0), (10.0, -1.0)], dtype=[("time", float), ("u_force", float)])
    res = fmpy.simulate_fmu(
        str(fmu.path),
        stop_time=10,
        output_interval=0.01,
        input=sig,
        output=["H", "E_dissipated", "E_supplied"],
    )
    balance = res["H"] - res["H"][0] + res["E_dissipated"] - res["E_supplied"]
    assert np.abs(balance).max() < 1e-12
    assert res["E_dissipated"][-1] > 0.01 and abs(res["E_supplied"][-1]) > 0.01  # both terms at work
    # without input, the FMU is ph.simulate's discrete gradient step for step
    free = fmpy.simulate_fmu(str(fmu.path), stop_time=10, output_interval=0.1, output=["q", "p"])
    t = np.linspace(0, 10, 101)
    dg = ph.simulate(
        msd, [1, 0], t, params=VALS, integrator=ph.CFixedStep("discrete_gradient", 1e-3, cache_dir=cache)
    )
    assert np.abs(_states(free, ["q", "p"]) - dg.x).max() < 1e-12


def test_me_msd_valid_and_matches_simulate(tmp_path, cache):
    msd = mass_spring_damper()
    fmu = ph.export_fmu(msd, tmp_path / "msd_me.fmu", "me", params=VALS, x0=[1, 0], cache_dir=cache)
    assert validate_fmu(str(fmu.path)) == []
    assert fmu.variable("der(q)").derivative == fmu.variable("q").value_reference + 1
    res = fmpy.simulate_fmu(
        str(fmu.path),
        stop_time=10,
        output_interval=0.1,
        relative_tolerance=1e-10,
        output=["q", "p", "y_force"],
    )
    t = np.linspace(0, 10, 101)
    ref = ph.simulate(msd, [1, 0], t, params=VALS, integrator=TIGHT)
    assert np.abs(_states(res, ["q", "p"]) - ref.x).max() < 1e-6
    assert np.abs(res["y_force"] - ref.outputs["force"][:, 0]).max() < 1e-6


def test_line_loop_cs_and_me(tmp_path, cache, line):
    """Section IV line loop (templated network, 3 robots, 2 edges, 23 states)."""
    net, x0, vals = line
    names = list(net.state_names)
    t = np.linspace(0, 10, 101)
    ref = ph.simulate(net, x0, t, params=vals, integrator=TIGHT)
    cs = ph.export_fmu(net, tmp_path / "line.fmu", params=vals, x0=x0, cache_dir=cache)
    assert validate_fmu(str(cs.path)) == []
    res = fmpy.simulate_fmu(str(cs.path), stop_time=10, output_interval=0.1, output=[*names, "H"])
    same = ph.simulate(net, x0, t, params=vals, integrator=ph.CFixedStep("implicit", 1e-3, cache_dir=cache))
    assert np.abs(_states(res, names) - same.x).max() < 1e-12
    assert np.abs(_states(res, names) - ref.x).max() < 1e-6
    assert np.abs(res["H"] - ref.H).max() < 1e-6
    me = ph.export_fmu(net, tmp_path / "line_me.fmu", "me", params=vals, x0=x0, cache_dir=cache)
    assert validate_fmu(str(me.path)) == []
    res = fmpy.simulate_fmu(
        str(me.path), stop_time=10, output_interval=0.1, relative_tolerance=1e-10, output=[*names, "H"]
    )
    assert np.abs(_states(res, names) - ref.x).max() < 1e-6


def test_fmu_contents_sources_compile_and_reexport_is_identical(tmp_path, cache):
    msd = mass_spring_damper()
    a = ph.export_fmu(msd, tmp_path / "a.fmu", params=VALS, cache_dir=cache)
    b = ph.export_fmu(msd, tmp_path / "b.fmu", params=VALS, cache_dir=cache)
    assert a.path.read_bytes() == b.path.read_bytes() and a.guid == b.guid
    c = ph.export_fmu(msd, tmp_path / "c.fmu", params={**VALS, "c": 0.2}, cache_dir=cache)
    assert c.guid != a.guid  # another start value, another model description
    with zipfile.ZipFile(a.path) as zf:
        names = set(zf.namelist())
        assert {"modelDescription.xml", "binaries/linux64/mass_spring_damper.so"} <= names
        assert {"sources/fmi2Functions.h", "sources/LICENSE.txt", "sources/mass_spring_damper_fmu.c"} <= names
        assert b"BSD" in zf.read("sources/fmi2Functions.h")
        zf.extractall(tmp_path / "x")
    srcs = sorted((tmp_path / "x" / "sources").glob("*.c"))
    lib = ph.compile_c(srcs, "from_sources", cache_dir=cache)  # the sources alone build, -Werror
    assert lib.is_file()
    only = ph.export_fmu(msd, tmp_path / "src.fmu", params=VALS, binary=False)
    assert not any(n.startswith("binaries/") for n in zipfile.ZipFile(only.path).namelist())


def test_fmu_refuses_bad_parameters_at_initialisation(tmp_path, cache):
    """A start value that violates a declared assumption (m positive) fails in the FMU, named."""
    fmu = ph.export_fmu(mass_spring_damper(), tmp_path / "msd.fmu", params=VALS, cache_dir=cache)
    msgs = []
    with pytest.raises(Exception, match="fmi2ExitInitializationMode failed"):
        fmpy.simulate_fmu(str(fmu.path), start_values={"m": -1.0}, logger=lambda *a: msgs.append(a[-1]))
    assert b"parameter 'm' = -1: expected a positive value" in b"".join(msgs)
    msgs.clear()
    with pytest.raises(Exception, match="fmi2ExitInitializationMode failed"):
        fmpy.simulate_fmu(str(fmu.path), start_values={"dt": 0.0}, logger=lambda *a: msgs.append(a[-1]))
    assert b"parameter 'dt' = 0: expected a finite step size > 0" in b"".join(msgs)


def _refused(fmu, name: str, value: float) -> bytes:
    """The FMU's log when FMPy sets the parameter ``name`` to ``value``, which must fail its
    initialisation."""
    msgs: list[bytes] = []
    with pytest.raises(Exception, match="fmi2ExitInitializationMode failed"):
        fmpy.simulate_fmu(
            str(fmu.path), stop_time=0.01, start_values={name: value}, logger=lambda *a: msgs.append(a[-1])
        )
    return b"".join(msgs)


def test_fmu_refuses_a_non_integer_value_of_an_integer_parameter(tmp_path, cache):
    """A parameter declared integer (here the number of turns of a coil, scaling its energy)
    cannot be set to 0.5 through the FMU: the proofs were made for integer values."""
    q = sp.Symbol("q", real=True)
    n = sp.Symbol("n", integer=True, positive=True)
    coil = ph.PHSystem("coil", (q,), n * q**2 / 2, [[0]], R=[[1]], params=(n,), ports={"u": [[1]]})
    fmu = ph.export_fmu(coil, tmp_path / "coil.fmu", params={"n": 3}, cache_dir=cache)
    assert fmpy.simulate_fmu(str(fmu.path), stop_time=0.01, start_values={"n": 2.0}) is not None
    for value, what in ((0.5, "integer"), (-2.0, "positive")):
        assert f"parameter 'n' = {value:g}: expected a {what} value".encode() in _refused(fmu, "n", value)


def test_fmu_refuses_four_for_a_prime_parameter(tmp_path, cache):
    """A parameter declared prime takes 3 and 2^31 - 1 through the FMU and not 4 or 2^32 + 1 (641 *
    6700417): the C checks sympy's facts of the value as ph.simulate does (it took any integer)."""
    q = sp.Symbol("q", real=True)
    n = sp.Symbol("n", prime=True)
    coil = ph.PHSystem("coil", (q,), n * q**2 / 2, [[0]], R=[[1]], params=(n,), ports={"u": [[1]]})
    fmu = ph.export_fmu(coil, tmp_path / "coil.fmu", params={"n": 3}, cache_dir=cache)
    for good in (3.0, 2147483647.0):
        assert fmpy.simulate_fmu(str(fmu.path), stop_time=0.01, start_values={"n": good}) is not None
    for value in (4.0, 4294967297.0):
        assert f"parameter 'n' = {value:g}: expected a prime value".encode() in _refused(fmu, "n", value)


def test_export_fmu_errors_name_the_offender(tmp_path):
    msd = mass_spring_damper()
    with pytest.raises(ph.ExportError, match=r"kind 'fmi3': expected one of \['cs', 'me'\]"):
        ph.export_fmu(msd, tmp_path / "a.fmu", "fmi3", params=VALS)
    with pytest.raises(ph.ExportError, match=r"method 'euler': expected one of"):
        ph.export_fmu(msd, tmp_path / "a.fmu", params=VALS, method="euler")
    with pytest.raises(ph.ExportError, match=r"method 'rk4': a model-exchange FMU has no integrator"):
        ph.export_fmu(msd, tmp_path / "a.fmu", "me", params=VALS, method="rk4")
    with pytest.raises(ph.ExportError, match=r"dt = -1: expected a finite step size > 0"):
        ph.export_fmu(msd, tmp_path / "a.fmu", params=VALS, dt=-1)
    with pytest.raises(ph.ExportError, match=r"no value for \['c'\]"):
        ph.export_fmu(msd, tmp_path / "a.fmu", params={"m": 1, "k": 1})
    with pytest.raises(ph.ExportError, match=r"m = -1.0 violates its assumption positive"):
        ph.export_fmu(msd, tmp_path / "a.fmu", params={**VALS, "m": -1})
    with pytest.raises(ph.ExportError, match=r"x0: expected 2 values \(q, p\), found 3"):
        ph.export_fmu(msd, tmp_path / "a.fmu", params=VALS, x0=[1, 2, 3])
    with pytest.raises(
        ph.PHSymTypeError, match=r"model: expected a PHSystem, VectorField or templated Network"
    ):
        ph.export_fmu("msd", tmp_path / "a.fmu")
    # names: not identifiers, or colliding with what the FMU adds
    q, p = sp.Symbol("q'", real=True), sp.Symbol("p", real=True)
    dt, m = sp.symbols("dt m", positive=True)
    odd = ph.PHSystem("odd", (q, p), p**2 / (2 * m) + q**2 / 2, J=[[0, 1], [-1, 0]], params=(m,))
    with pytest.raises(ph.ExportError, match=r"state names \[\"q'\"\] are not identifiers"):
        ph.export_fmu(odd, tmp_path / "a.fmu", params=[1])
    clash = ph.PHSystem(
        "clash", (sp.Symbol("q", real=True), p), p**2 / (2 * dt), J=[[0, 1], [-1, 0]], params=(dt,)
    )
    with pytest.raises(ph.ExportError, match=r"names \['dt'\] are used twice"):
        ph.export_fmu(clash, tmp_path / "a.fmu", params=[1])
    vf = section_iv.scenario("line").system
    with pytest.raises(ph.ExportError, match=r"method 'discrete_gradient' needs a pH system"):
        ph.export_fmu(vf, tmp_path / "a.fmu", method="discrete_gradient")
    with pytest.raises(ph.ExportError, match=r"prefix 'a b' is not a C identifier"):
        ph.export_fmu(msd, tmp_path / "a.fmu", params=VALS, prefix="a b")


def test_export_fmu_path_errors(tmp_path):
    msd = mass_spring_damper()
    with pytest.raises(ph.ExportError, match=r"an FMU file name ends in '.fmu'"):
        ph.export_fmu(msd, tmp_path / "a.zip", params=VALS)
    with pytest.raises(ph.ExportError, match=r"the directory '.*nowhere' does not exist"):
        ph.export_fmu(msd, tmp_path / "nowhere" / "a.fmu", params=VALS)
    (tmp_path / "d.fmu").mkdir()
    with pytest.raises(ph.ExportError, match=r"is a directory"):
        ph.export_fmu(msd, tmp_path / "d.fmu", params=VALS)
    if os.geteuid() == 0:  # permission bits do not bind root: sysfs refuses new files
        ro = "/sys"
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
    with pytest.raises(ph.ExportError, match=r"cannot write in '.*' \(Permission denied\)"):
        ph.export_fmu(msd, os.path.join(ro, "a.fmu"), params=VALS)
    assert list(tmp_path.glob("*.tmp")) == []


def test_export_fmu_compile_failure_raises_with_the_compiler_message(tmp_path):
    with pytest.raises(ph.CompileError, match=r"C compilation failed"):
        ph.export_fmu(
            mass_spring_damper(), tmp_path / "a.fmu", params=VALS, compiler="false", cache_dir=tmp_path / "c"
        )
    assert not (tmp_path / "a.fmu").exists()  # nothing half-written is left


def test_cli_generate_fmu(tmp_path, capsys, line):
    """``phsym generate line --fmu`` writes the Section IV line loop's co-simulation FMU, whose
    start values are the scenario's (Table I, its initial state, dt = 1 ms)."""
    from phsym.cli import main

    out = tmp_path / "out"
    assert main(["generate", "line", "--fmu", "--out", str(out)]) == 0
    path = out / "line" / "line.fmu"
    assert f"wrote {path}" in capsys.readouterr().out
    assert validate_fmu(str(path)) == []
    net, x0, vals = line
    md = fmpy.read_model_description(str(path))
    start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    assert [start[n] for n in net.state_names] == pytest.approx(list(x0), abs=0)
    assert {k: start[k] for k in vals} == pytest.approx(vals, abs=0)
    assert start["dt"] == 1e-3 and md.coSimulation.modelIdentifier.startswith("formation_24")
    assert main(["generate", "network", "--fmu", "--out", str(tmp_path / "n")]) == 3
    assert "network is a template without a graph" in capsys.readouterr().err
    assert main(["generate", "line", "--fmu", "--controller", "--out", str(tmp_path / "c")]) == 3
    assert "--controller and --fmu exclude each other" in capsys.readouterr().err


def test_unrolled_vector_field_fmu_matches_network_fmu(tmp_path, cache, line):
    """The same Section IV line loop exported twice: the unrolled ``VectorField`` (dense
    Newton) and the templated network (block lower-triangular Newton), both SDIRK3 at 1 ms.
    Both solve each stage to the Newton tolerance 1e-12, so they agree far below 1e-9
    (measured 1.6e-13)."""
    net, x0, vals = line
    sc = section_iv.scenario("line")
    vf = ph.export_fmu(sc.system, tmp_path / "vf.fmu", params=sc.params, x0=sc.x0, cache_dir=cache)
    assert validate_fmu(str(vf.path)) == []
    nw = ph.export_fmu(net, tmp_path / "net.fmu", params=vals, x0=x0, cache_dir=cache)
    names = [*net.state_names, "H"]
    a = fmpy.simulate_fmu(str(vf.path), stop_time=5, output_interval=0.1, output=names)
    b = fmpy.simulate_fmu(str(nw.path), stop_time=5, output_interval=0.1, output=names)
    assert np.abs(_states(a, names) - _states(b, names)).max() < 1e-9


def test_cs_fmi_calls(tmp_path, cache, fmpy_callbacks):
    """The FMI 2.0 calls one by one (FMPy's FMU2Slave): a communication step that is not a
    multiple of dt is split into ceil(h / dt) equal steps; fixed parameters cannot be set once
    initialised; fmi2Reset restores the start values; a wrong GUID is refused."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    callbacks, msgs = fmpy_callbacks  # (conftest: FMPy's default callbacks can dangle)

    msd = mass_spring_damper()
    fmu = ph.export_fmu(msd, tmp_path / "msd.fmu", params=VALS, x0=[1, 0], cache_dir=cache)
    md = read_model_description(str(fmu.path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(str(fmu.path))
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipped,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="a",
    )
    slave.instantiate(callbacks=callbacks)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.0015)  # 2 steps of 0.75 ms
    got = slave.getReal([vr["q"], vr["p"]])
    want = ph.simulate(
        msd, [1, 0], [0, 0.0015], params=VALS, integrator=ph.CFixedStep("implicit", 7.5e-4, cache_dir=cache)
    ).x[-1]
    assert np.abs(np.array(got) - want).max() < 1e-15
    with pytest.raises(Exception, match="fmi2SetReal failed"):
        slave.setReal([vr["m"]], [2.0])
    assert b"are set before initialisation ends: variable 'm' (valueReference 0)" in msgs[-1]
    slave.reset()
    assert slave.getReal([vr["q"], vr["p"], vr["m"]]) == [1.0, 0.0, 1.0]
    slave.terminate()
    slave.freeInstance()
    wrong = FMU2Slave(guid="{0}", unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier)
    with pytest.raises(Exception, match="Failed to instantiate"):
        wrong.instantiate(callbacks=callbacks)
    assert b"fmuGUID does not match" in msgs[-1]
    shutil.rmtree(unzipped, ignore_errors=True)


def _two_ports() -> ph.PHSystem:
    """Two masses (one with a quartic spring) and two ports, one of dimension 2."""
    q1, q2, p1, p2 = sp.symbols("q1 q2 p1 p2", real=True)
    m, k = sp.symbols("m k", positive=True)
    H = (p1**2 + p2**2) / (2 * m) + k * (q1**2 + q2**2) / 2 + q1**4 / 4
    J = [[0, 0, 1, 0], [0, 0, 0, 1], [-1, 0, 0, 0], [0, -1, 0, 0]]
    ports = {"f": [[0, 0], [0, 0], [1, 0], [0, 1]], "g1": [[0], [0], [1], [1]]}
    R = sp.diag(0, 0, 0, sp.Rational(1, 10))
    return ph.PHSystem("two", (q1, q2, p1, p2), H, J=J, R=R, ports=ports, params=(m, k))


def test_port_outputs_in_port_order_and_a_system_without_params_or_ports(tmp_path, cache):
    """y_<port>_<k> for a port of dimension 2, port by port, equal ph.simulate's outputs; a
    system with neither parameters nor ports (empty variable ranges) builds, CS and ME."""
    s = _two_ports()
    fmu = ph.export_fmu(s, tmp_path / "two.fmu", params=[1, 2], x0=[1, 0.5, 0, 0], inputs=[0.1, -0.2, 0.3])
    assert [v.name for v in fmu.variables if v.causality in ("input", "output")] == [
        *("u_f_0", "u_f_1", "u_g1", "H", "y_f_0", "y_f_1", "y_g1")
    ]
    assert validate_fmu(str(fmu.path)) == []
    res = fmpy.simulate_fmu(
        str(fmu.path), stop_time=3, output_interval=0.1, output=["y_f_0", "y_f_1", "y_g1"]
    )
    ref = ph.simulate(
        s,
        [1, 0.5, 0, 0],
        np.linspace(0, 3, 31),
        params=[1, 2],
        inputs=[0.1, -0.2, 0.3],
        integrator=ph.CFixedStep("implicit", 1e-3, cache_dir=cache),
    )
    assert np.abs(_states(res, ["y_f_0", "y_f_1"]) - ref.outputs["f"]).max() < 1e-12
    assert np.abs(res["y_g1"] - ref.outputs["g1"][:, 0]).max() < 1e-12
    q, p = sp.symbols("q p", real=True)
    free = ph.PHSystem("free", (q, p), p**2 / 2 + q**2 / 2, J=[[0, 1], [-1, 0]])
    for kind, method in (("cs", "discrete_gradient"), ("me", None)):
        f = ph.export_fmu(
            free, tmp_path / f"free_{kind}.fmu", kind, method=method, x0=[1, 0], cache_dir=cache
        )
        assert validate_fmu(str(f.path)) == []
        res = fmpy.simulate_fmu(
            str(f.path), stop_time=3, output_interval=0.1, relative_tolerance=1e-10, output=["H"]
        )
        assert np.abs(res["H"] - 0.5).max() < (1e-13 if kind == "cs" else 1e-6)  # H is conserved


# a C importer that calls every FMI function of the FMU sources (argv: GUID, number of value
# references, 0 model exchange / 1 co-simulation)
_DRIVER = r"""
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi2Functions.h"
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list ap;
    (void)env;
    va_start(ap, message);
    fprintf(stdout, "log %s %d %s: ", name, (int)status, category);
    vfprintf(stdout, message, ap);
    fprintf(stdout, "\n");
    va_end(ap);
}
int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vr[4096];
    fmi2Real v[4096], x[4096];
    fmi2EventInfo info;
    fmi2Boolean enter, term;
    int i, n, cs, bad = 0;
    fmi2Component c;
    if (argc != 4) return 2;
    n = atoi(argv[2]);
    cs = atoi(argv[3]);
    if (fmi2Instantiate("wrong", cs ? fmi2CoSimulation : fmi2ModelExchange, "{0}", "", &cb, 0, 0)) return 3;
    if (fmi2Instantiate("kind", cs ? fmi2ModelExchange : fmi2CoSimulation, argv[1], "", &cb, 0, 0)) return 4;
    c = fmi2Instantiate("a", cs ? fmi2CoSimulation : fmi2ModelExchange, argv[1], "", &cb, 0, 1);
    if (!c) return 5;
    for (i = 0; i < n; ++i) vr[i] = (fmi2ValueReference)i;
    bad |= fmi2GetReal(c, vr, (size_t)n, v) != fmi2OK;
    bad |= fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK;
    bad |= fmi2EnterInitializationMode(c) != fmi2OK;
    bad |= fmi2ExitInitializationMode(c) != fmi2OK;
    if (cs) {
        for (i = 0; i < 50; ++i) bad |= fmi2DoStep(c, 0.01 * i, 0.01, fmi2True) != fmi2OK;
        bad |= fmi2DoStep(c, 0.5, 0.0015, fmi2True) != fmi2OK;
        bad |= fmi2DoStep(c, 0.5, -1.0, fmi2True) != fmi2Error;
    } else {
        bad |= fmi2NewDiscreteStates(c, &info) != fmi2OK;
        bad |= fmi2EnterContinuousTimeMode(c) != fmi2OK;
        bad |= fmi2SetTime(c, 0.1) != fmi2OK;
        bad |= fmi2GetEventIndicators(c, x, 0) != fmi2OK;
        bad |= fmi2CompletedIntegratorStep(c, fmi2True, &enter, &term) != fmi2OK;
    }
    bad |= fmi2GetReal(c, vr, (size_t)n, v) != fmi2OK;
    vr[0] = (fmi2ValueReference)n;
    bad |= fmi2GetReal(c, vr, 1, v) != fmi2Error;
    bad |= fmi2SetReal(c, vr, 1, v) != fmi2Error;
    bad |= fmi2GetDirectionalDerivative(c, vr, 1, vr, 1, v, x) != fmi2Error;
    bad |= fmi2GetFMUstate(c, NULL) != fmi2Error;
    bad |= fmi2Reset(c) != fmi2OK;
    bad |= fmi2GetContinuousStates(c, x, 1) != fmi2Error; /* nx does not match */
    bad |= fmi2Terminate(c) != fmi2OK;
    fmi2FreeInstance(c);
    printf("done %d\n", bad);
    return bad;
}
"""

SAN = ("-std=c99", "-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined")
SAN += ("-fno-sanitize-recover=all", "-Wall", "-Wextra", "-Werror", "-pedantic")


@pytest.mark.slow  # two sanitizer builds per kind: about 13 s each on the loaded 2-core machine
@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is needed for the sanitizers")
@pytest.mark.parametrize("kind", ["cs", "me"])
def test_fmu_sources_under_sanitizers(tmp_path, kind, line):
    """Every FMI function of the shipped sources, called from C, clean under
    -fsanitize=address,undefined (the msd with the discrete gradient, the line-loop network)."""
    import subprocess

    net, x0, vals = line
    for name, model, opts in (
        (
            "msd",
            mass_spring_damper(),
            {"params": VALS, "method": "discrete_gradient" if kind == "cs" else None},
        ),
        ("line", net, {"params": vals, "x0": x0}),
    ):
        fmu = ph.export_fmu(model, tmp_path / f"{name}.fmu", kind, binary=False, **opts)
        d = tmp_path / f"{name}_{kind}"
        zipfile.ZipFile(fmu.path).extractall(d)
        (d / "sources" / "driver.c").write_text(_DRIVER)
        exe = ph.compile_c(
            sorted((d / "sources").glob("*.c")), "driver", shared=False, flags=SAN, cache_dir=tmp_path / "c"
        )
        out = subprocess.run(
            [str(exe), fmu.guid, str(len(fmu.variables)), str(int(kind == "cs"))],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert out.returncode == 0 and "done 0" in out.stdout, out.stdout + out.stderr
        assert "runtime error" not in out.stderr and "AddressSanitizer" not in out.stderr, out.stderr
        assert "fmuGUID does not match" in out.stdout and "nx = 1, expected" in out.stdout
        assert ("communicationStepSize = -1" in out.stdout) == (kind == "cs")
