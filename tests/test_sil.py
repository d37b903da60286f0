"""Software in the loop (issue 15): the compiled per-robot controllers of law (24) at 100 Hz and
1 kHz on the plant (6), against the continuous-time true closed loop of Section IV."""

from __future__ import annotations

import pytest

from models.section_iv import physical_signals
from models.section_iv import simulate as continuous
from models.sil import compare, met_at, run_sil


@pytest.mark.parametrize("name", ["line", "triangle"])
def test_sil_converges_to_continuous_time_with_the_sampling_period(name):
    t_short = 5.0
    ref = physical_signals(name, continuous(name, t_final=20.0, dt_out=0.01))
    slow = run_sil(name, dt=0.01, t_final=20.0)
    err_slow = compare(slow, ref)
    # 100 Hz: within a few mm, mrad, cm/s of continuous time (largest in the initial transient)
    assert err_slow["phi"] < 5e-3 and err_slow["v_f"] < 3e-2 and err_slow["z"] < 1e-2
    # the heading and velocity objectives (1 % from some time on to the end), as in continuous time
    met = met_at(slow)
    assert met["phi"] is not None and met["phi"] < 15.0
    assert met["v_f"] is not None and met["v_f"] < 15.0
    # ten times the rate: the error shrinks (first order: zero-order hold, implicit Euler)
    ref_fast = physical_signals(name, continuous(name, t_final=t_short, dt_out=0.001))
    fast = run_sil(name, dt=0.001, t_final=t_short)
    err_fast = compare(fast, ref_fast)
    n = round(t_short / 0.01) + 1
    head = {k: v[:n] for k, v in ref.items()}
    short = type(slow)(slow.name, slow.dt, slow.t[:n], {k: v[:n] for k, v in slow.signals.items()}, slow.real)
    err_short = compare(short, head)
    for group in ("phi", "v_f", "z"):
        assert err_fast[group] < 0.2 * err_short[group], (group, err_fast, err_short)


def test_sil_with_measurement_noise_meets_heading_and_velocity():
    run = run_sil("line", dt=0.01, t_final=20.0, noise_std=1e-3, seed=1)
    met = met_at(run)
    assert met["phi"] is not None and met["v_f"] is not None
