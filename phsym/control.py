"""Export to python-control: a pH system as a ``control.NonlinearIOSystem``.

python-control is an optional dependency (``pip install "phsym[control]"``); it is imported
only when :func:`to_control` is called.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy as sp

from .casadi_export import ExportError, output_labels, param_vector, to_casadi
from .errors import PHSymTypeError
from .system import PHSystem

if TYPE_CHECKING:  # pragma: no cover
    import control

__all__ = ["output_names", "to_control"]

_log = logging.getLogger("phsym")


def _signal(name: str) -> str:
    """A python-control signal name: dots (``"<system>.<port>"``) would read as subsystem paths."""
    return re.sub(r"[^0-9A-Za-z_]", "_", name)


def output_names(system: PHSystem) -> list[str]:
    """The output signal names of :func:`to_control`: ``y_<port>`` for a one-dimensional port,
    ``y_<port>_<k>`` (k = 0, 1, ...) otherwise, port by port; characters other than letters,
    digits and ``_`` become ``_``.

    Examples
    --------
    >>> from phsym.models.components import mass_spring_damper
    >>> output_names(mass_spring_damper())
    ['y_force']
    """
    return list(output_labels(system))


def to_control(
    system: PHSystem,
    params: Mapping[sp.Symbol | str, float] | Sequence[float] | None = None,
    *,
    name: str | None = None,
) -> control.NonlinearIOSystem:
    r"""The system as a python-control ``NonlinearIOSystem`` (continuous time).

    States are named after the state symbols, inputs after the port input symbols
    (``system.inputs`` order) and outputs after the ports (see :func:`output_names`); the
    outputs are the port outputs :math:`y_p = g_p^T \nabla H` (no feed-through). The
    right-hand side and outputs are evaluated by the CasADi export (:func:`phsym.to_casadi`).

    Parameters
    ----------
    system : PHSystem
    params : mapping (symbol or name -> value) or sequence in ``system.params`` order
        Numeric values of every parameter; they must satisfy the symbols' assumptions.
        They become the python-control system's ``params``, so a simulation may override
        some of them by name (``input_output_response(..., params={"c": 1.0})``); an
        override must be finite and satisfy the assumptions too (an :class:`ExportError`
        naming it when the system is evaluated).
    name : str, optional
        The python-control system name (default: ``system.name``).

    Returns
    -------
    control.NonlinearIOSystem

    Raises
    ------
    ExportError
        A parameter without a value (the message names it), an unknown parameter, a value
        that violates its assumption.
    PHSymTypeError
        ``system`` is not a :class:`~phsym.PHSystem`.
    ImportError
        python-control is not installed.

    Examples
    --------
    >>> import control
    >>> from phsym.models.components import mass_spring_damper
    >>> msd = to_control(mass_spring_damper(), {"m": 1.0, "k": 4.0, "c": 0.5})
    >>> msd.state_labels, msd.input_labels, msd.output_labels
    (['q', 'p'], ['u_force'], ['y_force'])
    >>> lin = msd.linearize([0, 0], [0])
    >>> lin.A
    array([[ 0. ,  1. ],
           [-4. , -0.5]])
    """
    if not isinstance(system, PHSystem):
        raise PHSymTypeError(f"to_control: expected a PHSystem, found {type(system).__name__}")
    try:
        import control as ct
    except ImportError as exc:  # pragma: no cover - the test extra installs it
        raise ImportError("phsym.to_control needs python-control: pip install 'phsym[control]'") from exc
    names = [s.name for s in system.params]
    try:
        values = param_vector(system, params)
    except ExportError as exc:
        raise ExportError(exc.problems, context=f"to_control({system.name!r})") from None
    model = to_casadi(system)
    nu = len(system.inputs)

    checked: list[tuple[float, ...]] = [tuple(values)]

    def pvec(current: Mapping[str, Any]) -> np.ndarray:
        """The parameters of this call: python-control's ``params`` override the defaults by
        name, and an override is held to the same domains as the defaults (checked once per
        new set of values, not at every evaluation)."""
        v = np.array([float(current[n]) for n in names], dtype=float)
        key = tuple(v.tolist())
        if key != checked[0]:
            try:
                param_vector(system, v.tolist())
            except ExportError as exc:
                raise ExportError(exc.problems, context=f"to_control({system.name!r}): params") from None
            checked[0] = key
        return v

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, current: Mapping[str, Any]) -> np.ndarray:
        uu = np.asarray(u, dtype=float).reshape(-1) if nu else np.zeros(0)
        return np.asarray(model.f(x, uu, pvec(current)), dtype=float).reshape(-1)

    def outfcn(t: float, x: np.ndarray, u: np.ndarray, current: Mapping[str, Any]) -> np.ndarray:
        uu = np.asarray(u, dtype=float).reshape(-1) if nu else np.zeros(0)
        return np.asarray(model.y(x, uu, pvec(current)), dtype=float).reshape(-1)

    sysname = name or _signal(system.name)
    _log.debug("to_control: %s with %d states, %d inputs", sysname, system.n, nu)
    return ct.nlsys(
        updfcn,
        outfcn,
        states=[s.name for s in system.states],
        inputs=[_signal(u.name) for u in system.inputs],
        outputs=output_names(system),
        params=dict(zip(names, values, strict=True)),
        name=sysname,
        dt=0,
    )
