"""FMU export (ph.export_fmu) and FMPy co-simulation of the Section IV line loop: the time to
write each FMU (generation + build, with a cold build cache), and the wall time of 60 s of the
loop (60,000 SDIRK3 steps of 1 ms) through FMPy against ph.simulate with the same C integrator.

    python benchmarks/fmu.py
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import fmpy
import numpy as np

import phsym as ph
from phsym.models import section_iv
from phsym.models.components import mass_spring_damper
from phsym.models.formation import formation_template


def main() -> dict:
    out: dict = {}
    with tempfile.TemporaryDirectory() as d:
        cache = Path(d) / "cache"
        t0 = time.perf_counter()
        ph.export_fmu(mass_spring_damper(), f"{d}/msd.fmu", params=[1, 1, 0.1], cache_dir=cache)
        out["export_msd_s"] = time.perf_counter() - t0
        net = formation_template().on(ph.Graph.line(3))
        sc = section_iv.scenario("line")
        names = [s.name for s in sc.system.states]
        x0 = np.array(sc.x0)[[names.index(n) for n in net.state_names]]
        vals = {s.name: float(v) for s, v in section_iv.table_values().items()}
        vals = {k: v for k, v in vals.items() if k in {s.name for s in net.params}}
        t0 = time.perf_counter()
        fmu = ph.export_fmu(net, f"{d}/line.fmu", params=vals, x0=x0, cache_dir=cache)
        out["export_line_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        fmpy.simulate_fmu(str(fmu.path), stop_time=60, output_interval=0.1, output=["H"])
        out["fmpy_line_60s_s"] = time.perf_counter() - t0
        integ = ph.CFixedStep("implicit", 1e-3, cache_dir=cache)
        ph.simulate(net, x0, [0, 0.1], params=vals, integrator=integ)  # build outside the timing
        t0 = time.perf_counter()
        ph.simulate(net, x0, np.linspace(0, 60, 601), params=vals, integrator=integ)
        out["ph_simulate_line_60s_s"] = time.perf_counter() - t0
    return out


if __name__ == "__main__":
    res = main()
    print(json.dumps(res, indent=1))
    (Path(__file__).parent / "results" / "fmu.json").write_text(json.dumps(res, indent=1) + "\n")
