"""Simulation results as labelled arrays: xarray and pandas (optional dependencies).

The implementations behind :meth:`phsym.SimulationResult.to_xarray` and
:meth:`phsym.SimulationResult.to_dataframe`; xarray and pandas are imported only when called.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import PHSymError

if TYPE_CHECKING:  # pragma: no cover
    import pandas
    import xarray

    from .simulate import SimulationResult

__all__ = ["state_labels", "to_dataframe", "to_xarray"]


def _need(module: str, extra: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - the test extra installs both
        raise ImportError(f"this needs {module}: pip install 'phsym[{extra}]'") from exc


def _state_names(system: Any) -> list[str]:
    return list(getattr(system, "state_names", None) or [s.name for s in system.states])


def _output_names(outputs: dict[str, np.ndarray]) -> tuple[list[str], list[str]]:
    names: list[str] = []
    ports: list[str] = []
    for port, y in outputs.items():
        base = "y_" + re.sub(r"[^0-9A-Za-z_]", "_", port)
        m = np.asarray(y).shape[1] if np.ndim(y) == 2 else 1
        names.extend([base] if m == 1 else [f"{base}_{k}" for k in range(m)])
        ports.extend([port] * m)
    return names, ports


def state_labels(system: Any) -> dict[str, list[Any]]:
    """Per-state labels of a network's states, for the ``state`` coordinate.

    * a graph-templated :class:`~phsym.Network`: ``part`` (``"node_<i>"`` or
      ``"edge_<j>"``, 1-based: the robot or the edge a state belongs to) and ``variable``
      (the kernel's state name);
    * a :class:`~phsym.PHSystem` built by :func:`phsym.interconnect` or :func:`phsym.network`
      (possibly then damped, substituted or renamed): ``part``, the name of the part each
      state comes from;
    * anything else: no labels (an empty dict).

    Examples
    --------
    >>> import phsym as ph
    >>> from phsym.models.components import mass, spring
    >>> net = ph.network(ph.line_incidence(2), nodes=mass("m"), edges=spring("s"),
    ...                  node_port="force", edge_port="in", unrolled=True)
    >>> state_labels(net)
    {'part': ['m_1', 'm_2', 's']}
    """
    from .compose import CoordinateChange, Derivation, Interconnection
    from .templated import Network

    if isinstance(system, Network):
        g = system.graph
        nodes = [system.node_kernel(i).states for i in range(g.n_nodes)]
        edges = [system.edge_kernel(j).states for j in range(g.n_edges)]
        part = [f"node_{i + 1}" for i, xs in enumerate(nodes) for _ in xs]
        part += [f"edge_{j + 1}" for j, xs in enumerate(edges) for _ in xs]
        var = [s.name for xs in (*nodes, *edges) for s in xs]
        return {"part": part, "variable": var}
    n = getattr(system, "n", None)
    d = getattr(system, "derivation", None)
    # damping, substitution and renaming keep the state order of their one part
    while (
        isinstance(d, Derivation)
        and not isinstance(d, (Interconnection, CoordinateChange))
        and len(d.parts) == 1
        and d.parts[0].n == n
    ):
        d = d.parts[0].derivation
    if not isinstance(d, Interconnection):
        return {}
    labels: list[str | None] = [None] * (n or 0)
    for sub in d.parts:
        start = d.offsets.get(sub.name)
        if start is None or start + sub.n > len(labels):
            return {}
        for i in range(start, start + sub.n):
            labels[i] = sub.name
    if any(lab is None for lab in labels):
        return {}
    return {"part": [str(lab) for lab in labels]}


def _attrs(result: SimulationResult) -> dict[str, Any]:
    """Scalars only (netCDF-safe): the system name, the integrator, numeric statistics."""
    attrs: dict[str, Any] = {"system": result.system.name, "integrator": result.integrator}
    for k, v in result.stats.items():
        if isinstance(v, (bool, np.bool_)):
            attrs[f"stats_{k}"] = int(v)
        elif isinstance(v, (int, float, str, np.integer, np.floating)):
            attrs[f"stats_{k}"] = v
    return attrs


def to_xarray(result: SimulationResult) -> xarray.Dataset:
    """The result as an ``xarray.Dataset`` (see :meth:`phsym.SimulationResult.to_xarray`)."""
    xr = _need("xarray", "data")
    names = _state_names(result.system)
    coords: dict[str, Any] = {"time": ("time", np.asarray(result.t)), "state": ("state", names)}
    for label, values in state_labels(result.system).items():
        coords[label] = ("state", values)
    data: dict[str, Any] = {
        "x": (("time", "state"), np.asarray(result.x)),
        "H": ("time", np.asarray(result.H)),
        "dHdt": ("time", np.asarray(result.dHdt)),
    }
    if result.dissipation is not None:
        data["dissipation"] = ("time", np.asarray(result.dissipation))
    if result.supply is not None:
        data["supply"] = ("time", np.asarray(result.supply))
    if result.outputs:
        onames, oports = _output_names(dict(result.outputs))
        Y = np.hstack([np.asarray(y).reshape(len(result.t), -1) for y in result.outputs.values()])
        coords["output"] = ("output", onames)
        coords["port"] = ("output", oports)
        data["y"] = (("time", "output"), Y)
    ds = xr.Dataset(data, coords=coords, attrs=_attrs(result))
    ds["x"].attrs["long_name"] = "state"
    ds["H"].attrs["long_name"] = "Hamiltonian (stored energy)"
    ds["dHdt"].attrs["long_name"] = "dH/dt = supply - dissipation"
    if "y" in ds:
        ds["y"].attrs["long_name"] = "port outputs y = g^T grad H"
    return ds


def to_dataframe(result: SimulationResult) -> pandas.DataFrame:
    """The result as a wide ``pandas.DataFrame`` (see :meth:`phsym.SimulationResult.to_dataframe`)."""
    pd = _need("pandas", "data")
    names = _state_names(result.system)
    cols: dict[str, np.ndarray] = {}
    clashes: list[str] = []

    def put(name: str, values: np.ndarray) -> None:
        if name in cols:
            clashes.append(name)
        cols[name] = np.asarray(values)

    for i, name in enumerate(names):
        put(name, result.x[:, i])
    put("H", result.H)
    put("dHdt", result.dHdt)
    if result.dissipation is not None:
        put("dissipation", result.dissipation)
    if result.supply is not None:
        put("supply", result.supply)
    if result.outputs:
        onames, _ = _output_names(dict(result.outputs))
        Y = np.hstack([np.asarray(y).reshape(len(result.t), -1) for y in result.outputs.values()])
        for k, name in enumerate(onames):
            put(name, Y[:, k])
    if clashes:
        raise PHSymError(
            f"to_dataframe: columns {sorted(set(clashes))} would appear twice (a state is named like "
            "an energy column or an output); use to_xarray(), which keeps them apart"
        )
    return pd.DataFrame(cols, index=pd.Index(np.asarray(result.t), name="time"))
