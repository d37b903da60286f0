"""SimulationResult as xarray / pandas: named dimensions, network labels, round trips."""

from __future__ import annotations

import io

import numpy as np
import pytest
import sympy as sp

import phsym as ph
from phsym.models.components import mass_spring_damper, spring

xr = pytest.importorskip("xarray")
pd = pytest.importorskip("pandas")

MSD = {"m": 1.0, "k": 2.0, "c": 0.3}
T = np.linspace(0.0, 2.0, 11)


def _msd_result() -> ph.SimulationResult:
    return ph.simulate(mass_spring_damper(), [1.0, 0.0], T, params=MSD, inputs=[0.2])


def _chain() -> ph.Network:
    q, p, a, yh, yt, z = sp.symbols("q p a yh yt z", real=True)
    m, k = sp.symbols("m k", positive=True)
    node = ph.NodeKernel((q, p), (a,), [p / m, a], [p / m], hamiltonian=p**2 / (2 * m))
    edge = ph.EdgeKernel((z,), (yh,), (yt,), [yh - yt], [-k * z], [k * z], hamiltonian=k * z**2 / 2)
    return ph.NetworkTemplate("chain", node, edge, (m, k)).on(ph.Graph.line(3))


def test_xarray_dimensions_and_values():
    res = _msd_result()
    ds = res.to_xarray()
    assert dict(ds.x.sizes) == {"time": len(T), "state": 2}
    assert ds.state.values.tolist() == ["q", "p"]
    np.testing.assert_array_equal(ds.time.values, res.t)
    np.testing.assert_array_equal(ds.x.values, res.x)
    np.testing.assert_array_equal(ds.x.sel(state="p").values, res.state("p"))
    for name in ("H", "dHdt", "dissipation", "supply"):
        np.testing.assert_array_equal(ds[name].values, getattr(res, name))
    assert ds.y.dims == ("time", "output") and ds.output.values.tolist() == ["y_force"]
    assert ds.port.values.tolist() == ["force"]
    np.testing.assert_array_equal(ds.y.values, res.outputs["force"])
    assert ds.attrs["system"] == "mass_spring_damper" and ds.attrs["integrator"] == "cvodes"


def test_xarray_netcdf_round_trip(tmp_path):
    ds = _msd_result().to_xarray()
    path = tmp_path / "res.nc"
    ds.to_netcdf(path, engine="scipy")
    with xr.open_dataset(path, engine="scipy") as back:
        back = back.load()
    xr.testing.assert_identical(back, ds)


def test_dataframe_round_trip():
    res = _msd_result()
    df = res.to_dataframe()
    assert df.index.name == "time"
    assert list(df.columns) == ["q", "p", "H", "dHdt", "dissipation", "supply", "y_force"]
    back = pd.read_csv(io.StringIO(df.to_csv()), index_col="time")
    pd.testing.assert_frame_equal(back, df, check_exact=False, rtol=1e-15)
    np.testing.assert_array_equal(df[["q", "p"]].to_numpy(), res.x)
    # the dataframe is the xarray dataset flattened
    ds = res.to_xarray()
    np.testing.assert_array_equal(ds.x.to_pandas().to_numpy(), df[["q", "p"]].to_numpy())


def test_templated_network_has_per_robot_coordinates():
    net = _chain()
    res = ph.simulate(net, np.linspace(0.1, 0.8, net.n), T, params={"m": 1.0, "k": 2.0})
    ds = res.to_xarray()
    assert ds.part.values.tolist() == ["node_1"] * 2 + ["node_2"] * 2 + ["node_3"] * 2 + ["edge_1", "edge_2"]
    assert ds.variable.values.tolist() == ["q", "p"] * 3 + ["z", "z"]
    robot2 = ds.x.where(ds.part == "node_2", drop=True)
    assert robot2.state.values.tolist() == ["q_2", "p_2"]
    np.testing.assert_array_equal(robot2.values, res.x[:, 2:4])
    # per robot, per variable: a (time, part, variable) array for the nodes
    nodes = ds.x.where(ds.part.str.startswith("node"), drop=True)
    by_robot = nodes.set_index(state=["part", "variable"]).unstack("state")
    assert dict(by_robot.sizes) == {"time": len(T), "part": 3, "variable": 2}
    np.testing.assert_array_equal(by_robot.sel(part="node_3", variable="p").values, res.state("p_3"))
    assert "y" not in ds and "dissipation" not in ds  # an explicit network: no ports, no split


def test_composed_network_has_part_coordinates_through_damping():
    d, m = sp.symbols("d m", positive=True)
    p_ = sp.Symbol("p", real=True)
    node = ph.PHSystem("r", (p_,), p_**2 / (2 * m), [[0]], ports={"f": [[1]], "drag": [[1]]}, params=(m,))
    net = ph.network(
        ph.line_incidence(3), nodes=node, edges=spring("s"), node_port="f", edge_port="in", unrolled=True
    )
    damped = ph.add_damper(
        net, [net.port(f"r_{i}.drag") for i in (1, 2)], sp.eye(2) * d, params=(d,), name="damped"
    )
    res = ph.simulate(damped, [0.1, 0.2, 0.3, 0.0, 0.0], T, params={"m": 1.0, "k": 1.0, "d": 0.5})
    ds = res.to_xarray()
    assert ds.part.values.tolist() == ["r_1", "r_2", "r_3", "s_1", "s_2"]
    assert ds.port.values.tolist() == ["r_3.drag"]  # the one port left open
    assert ds.output.values.tolist() == ["y_r_3_drag"]


def test_plain_system_has_no_part_coordinate():
    assert "part" not in _msd_result().to_xarray().coords


def test_dataframe_column_clash_is_named():
    H, x = sp.symbols("H x", real=True)
    sys = ph.PHSystem("clash", (H, x), (H**2 + x**2) / 2, [[0, 1], [-1, 0]])
    res = ph.simulate(sys, [1.0, 0.0], T)
    with pytest.raises(ph.PHSymError, match=r"columns \['H'\] would appear twice"):
        res.to_dataframe()
    assert res.to_xarray().state.values.tolist() == ["H", "x"]
