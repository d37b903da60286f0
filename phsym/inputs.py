"""Time-varying port inputs for :func:`phsym.simulate`: held samples and callables.

An input of a simulation is one of

- a constant vector (``system.inputs`` order), as before;
- :class:`Samples` ``(t_k, u_k)`` with a zero-order hold (``"zoh"``: ``u(t) = u_k`` on
  ``[t_k, t_k+1)``) or a linear hold (``"linear"``: linear interpolation on ``[t_k, t_k+1]``);
- a callable ``u(t)`` returning the input vector: it is evaluated at the output times ``t``
  of the simulation only and held linearly between them, i.e. it becomes
  ``Samples(t, [u(t_0), u(t_1), ...], hold="linear")``. The simulation is then exact (to the
  integrator's tolerance or order) for that piecewise-linear input; an input that is not
  linear between output times is approximated with the error of linear interpolation,
  ``O(h^2)`` for an output spacing ``h`` (refine ``t``, or pass :class:`Samples` on a finer
  grid).

:func:`held_input` turns any of them into a :class:`HeldInput`: the segments between the
breakpoints (the output times and the sample times inside the simulated interval), each
with the input at its start and at its end. A sample time within round-off of an output time
is taken as that output time: within :data:`SNAP` relative to the times' scale, but at most
:data:`SNAP_SPACING` of the smallest output spacing (at t ~ 1e9 s, 1e-12 relative is 1 ms,
which moved a switch 0.5 ms from an output time onto it), and at least :data:`SNAP_ULPS`
units in the last place of the scale (what ``np.linspace`` and sums of steps are off by).
The integrators integrate segment by segment, so a step of a zero-order hold is never
smeared over an integrator step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import PHSymError

__all__ = ["HOLDS", "HeldInput", "InputError", "Samples", "held_input"]

HOLDS = ("zoh", "linear")
SNAP = 1e-12  # a sample time this close (relative to the times' scale) to an output time is it
SNAP_SPACING = 1e-6  # ... but never farther than this fraction of the smallest output spacing
SNAP_ULPS = 64  # ... and always within this many units in the last place of the times' scale


class InputError(PHSymError, ValueError):
    """An input of a simulation that is not valid; the message names it and what was expected."""


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _bad_entries(a: np.ndarray) -> list[str]:
    """Indices of non-finite entries (at most 5), as ``[k]`` or ``[k, j]``."""
    idx = np.argwhere(~np.isfinite(a))[:5]
    return [f"[{', '.join(str(int(i)) for i in row)}]" for row in idx]


@dataclass(frozen=True, eq=False)
class Samples:
    """Input samples ``u(t[k]) = values[k]`` held between the sample times.

    A simulation grid must lie within ``[t[0], t[-1]]``: nothing is extrapolated.

    Parameters
    ----------
    t : (K,) array_like
        Finite, strictly increasing sample times.
    values : (K,) or (K, m) array_like
        Finite input values, one row per sample time, columns in ``system.inputs`` order;
        a 1-D array is one input.
    hold : {"zoh", "linear"}
        Zero-order hold (``"zoh"``): ``u(t) = values[k]`` for ``t[k] <= t < t[k+1]``, and
        ``values[-1]`` at ``t[-1]``. Linear hold (``"linear"``): linear interpolation on
        each ``[t[k], t[k+1]]`` (needs K >= 2).

    Examples
    --------
    >>> u = Samples([0.0, 1.0, 2.0], [0.0, 1.0, 4.0], hold="linear")
    >>> u.m, u([0.5, 1.5, 2.0]).ravel().tolist()
    (1, [0.5, 2.5, 4.0])
    >>> Samples([0.0, 1.0, 2.0], [0.0, 1.0, 4.0])([0.5, 1.0, 2.0]).ravel().tolist()
    [0.0, 1.0, 4.0]
    >>> Samples([0.0, 2.0, 1.0], [0.0, 1.0, 4.0])
    Traceback (most recent call last):
    ...
    phsym.inputs.InputError: Samples: t must be strictly increasing: t[1] = 2 >= t[2] = 1
    """

    t: Any
    values: Any
    hold: str = "zoh"

    def __post_init__(self) -> None:
        problems: list[str] = []
        if self.hold not in HOLDS:
            problems.append(f"hold: expected one of {list(HOLDS)}, found {self.hold!r}")
        try:
            t = np.asarray(self.t, dtype=float)
            v = np.asarray(self.values, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"Samples: t and values must be numeric arrays ({exc})") from None
        if t.ndim != 1 or t.size < 1:
            problems.append(f"t: expected a 1-D array of at least one time, found shape {t.shape}")
        else:
            bad = _bad_entries(t)
            if bad:
                problems.append(f"t: entries {', '.join(f't{b}' for b in bad)} are not finite")
            else:
                d = np.nonzero(np.diff(t) <= 0)[0]
                if d.size:
                    k = int(d[0])
                    problems.append(
                        f"t must be strictly increasing: t[{k}] = {t[k]:g} >= t[{k + 1}] = {t[k + 1]:g}"
                    )
            if self.hold == "linear" and t.size < 2:
                problems.append("hold 'linear' needs at least two samples")
        if v.ndim == 1:
            v = v.reshape(-1, 1)
        if v.ndim != 2:
            problems.append(f"values: expected (K,) or (K, m), found shape {np.shape(self.values)}")
        else:
            if t.ndim == 1 and v.shape[0] != t.size:
                problems.append(f"values: expected {t.size} rows (one per sample time), found {v.shape[0]}")
            bad = _bad_entries(v)
            if bad:
                problems.append(f"values: entries {', '.join(f'values{b}' for b in bad)} are not finite")
        if problems:
            if len(problems) == 1:
                raise InputError(f"Samples: {problems[0]}")
            raise InputError(problems, context="Samples")
        object.__setattr__(self, "t", _readonly(t))
        object.__setattr__(self, "values", _readonly(v))

    @property
    def m(self) -> int:
        """The number of inputs (columns of ``values``)."""
        return int(self.values.shape[1])

    def __call__(self, times: Sequence[float] | np.ndarray) -> np.ndarray:
        """The held input at ``times`` (within ``[t[0], t[-1]]``), shape (len(times), m);
        right-continuous for the zero-order hold."""
        tt = np.asarray(times, dtype=float).reshape(-1)
        self._check_covers(tt, "times")
        if self.hold == "linear":
            return np.stack([np.interp(tt, self.t, self.values[:, j]) for j in range(self.m)], 1)
        k = np.searchsorted(self.t, tt, side="right") - 1
        return self.values[k]

    def _check_covers(self, tt: np.ndarray, what: str) -> None:
        lo, hi = float(self.t[0]), float(self.t[-1])
        out = tt[(tt < lo) | (tt > hi)]
        if out.size:
            raise InputError(
                f"{what}: {out[:5].tolist()} lie outside the samples' interval [{lo:g}, {hi:g}] "
                "(inputs are not extrapolated)"
            )


@dataclass(frozen=True, eq=False)
class HeldInput:
    """An input as segments: on ``[times[k], times[k+1]]``,
    ``u(t) = start[k] + (t - times[k]) / (times[k+1] - times[k]) * (end[k] - start[k])``.

    ``out`` are the indices in ``times`` of the simulation's output times, ``at_outputs``
    the input there (as :class:`Samples` defines it: right-continuous). ``hold`` is ``"zoh"``
    (``end == start``) or ``"linear"``.
    """

    times: np.ndarray
    start: np.ndarray
    end: np.ndarray
    out: np.ndarray
    at_outputs: np.ndarray
    hold: str

    @property
    def segments(self) -> int:
        return len(self.times) - 1


def _vector_shape_problem(a: np.ndarray) -> str | None:
    """Why ``a`` is not one input vector: a 2-D array with more than one row and more than one
    column (a table of samples, say) is not flattened into one."""
    if sum(d > 1 for d in a.shape) > 1:
        return f"an array of shape {a.shape}, not a vector"
    return None


def _constant(spec: Any, m: int, names: Sequence[str]) -> np.ndarray:
    try:
        arr = np.asarray(spec, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"inputs: expected {m} numbers ({list(names)}), a callable u(t) or phsym.Samples, "
            f"found {type(spec).__name__} {spec!r}"
        ) from None
    shape = _vector_shape_problem(arr)
    if shape:
        raise InputError(
            f"inputs: expected {m} values ({list(names)}), found {shape} "
            "(time-varying inputs are phsym.Samples(t, values) or a callable u(t))"
        )
    uv = arr.reshape(-1)
    if uv.size != m:
        hint = "; time-varying inputs are phsym.Samples(t, values) or a callable u(t)" if uv.size > m else ""
        raise InputError(f"inputs: expected {m} values ({list(names)}), found {uv.size}{hint}")
    bad = [n for n, x in zip(names, uv, strict=True) if not np.isfinite(x)]
    if bad:
        raise InputError(f"inputs: values of {bad} are not finite")
    return uv


def _sampled_callable(fn: Callable[[float], Any], m: int, names: Sequence[str], tt: np.ndarray) -> Samples:
    rows = []
    for tk in tt:
        try:
            arr = np.asarray(fn(float(tk)), dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"inputs: u({tk:g}) is not a numeric vector ({exc})") from None
        shape = _vector_shape_problem(arr)
        if shape:
            raise InputError(f"inputs: u({tk:g}) is {shape}, expected {m} values ({list(names)})")
        val = arr.reshape(-1)
        if val.size != m:
            raise InputError(f"inputs: u({tk:g}) has {val.size} values, expected {m} ({list(names)})")
        if not np.all(np.isfinite(val)):
            bad = [n for n, x in zip(names, val, strict=True) if not np.isfinite(x)]
            raise InputError(f"inputs: u({tk:g}) is not finite for {bad}")
        rows.append(val)
    return Samples(tt, np.vstack(rows), hold="linear" if len(tt) > 1 else "zoh")


def held_input(spec: Any, m: int, names: Sequence[str], tt: np.ndarray) -> np.ndarray | HeldInput:
    """The input of a simulation over the output times ``tt``: a constant vector (``spec``
    None (zeros), or numbers) or a :class:`HeldInput` (``spec`` a :class:`Samples` or a
    callable, see the module docstring).

    Raises
    ------
    InputError
        Naming the input and what was expected: wrong number of inputs, values that are not
        finite, output times outside the samples.

    Examples
    --------
    >>> h = held_input(Samples([0.0, 1.5, 3.0], [1.0, 2.0, 3.0]), 1, ["u"], np.array([0.0, 1.0, 2.0]))
    >>> h.times.tolist(), h.start.ravel().tolist(), h.out.tolist()
    ([0.0, 1.0, 1.5, 2.0], [1.0, 1.0, 2.0], [0, 1, 3])
    """
    if spec is None:
        return np.zeros(m)
    if not isinstance(spec, Samples) and callable(spec):
        spec = _sampled_callable(spec, m, names, tt)
    if not isinstance(spec, Samples):
        return _constant(spec, m, names)
    if spec.m != m:
        raise InputError(
            f"inputs: the samples have {spec.m} column{'s' if spec.m != 1 else ''}, the system has {m} "
            f"input{'s' if m != 1 else ''} ({list(names)})"
        )
    scale = max(float(np.abs(tt).max()), float(tt[-1] - tt[0]))
    tol = SNAP * scale
    if len(tt) > 1:
        tol = min(tol, SNAP_SPACING * float(np.diff(tt).min()))
    tol = max(tol, SNAP_ULPS * float(np.spacing(scale)))
    lo, hi = spec.t[0], spec.t[-1]
    spec._check_covers(tt[(tt < lo - tol) | (tt > hi + tol)], "t (the simulation's output times)")
    if m == 0:
        return np.zeros(0)
    if len(tt) == 1:
        return spec(tt)[0]
    # a sample time within round-off of an output time (np.linspace gives 1.2000000000000002
    # for 1.2) is that output time: no segment of zero length, and the hold switches there
    at = tt.copy()  # where the hold is evaluated at each output time
    cand = spec.t[(spec.t > tt[0] - tol) & (spec.t < tt[-1] + tol)]
    j = np.clip(np.searchsorted(tt, cand), 1, len(tt) - 1)
    near = np.where(np.abs(tt[j - 1] - cand) <= np.abs(tt[j] - cand), j - 1, j)
    close = np.abs(tt[near] - cand) <= tol
    at[near[close]] = cand[close]
    inside = cand[~close]  # strictly inside (t[0], t[-1]): a breakpoint of its own
    times = np.union1d(tt, inside)
    out = np.searchsorted(times, tt)
    ev = times.copy()
    ev[out] = at
    ev = np.clip(ev, spec.t[0], spec.t[-1])
    start = spec(ev[:-1])
    end = start if spec.hold == "zoh" else spec(ev[1:])
    return HeldInput(
        times=_readonly(times),
        start=_readonly(start),
        end=_readonly(end),
        out=out,
        at_outputs=_readonly(spec(ev[out])),
        hold=spec.hold,
    )
