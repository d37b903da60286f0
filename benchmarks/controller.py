"""Each robot's controller of law (24) (generated/controller/): Cortex-M4F object sizes (zig cc,
-O2, both real types), the native time per step (a C loop, no Python in the timing) and the
number of instructions one ``step`` executes as Cortex-M4F code (below).

Instructions per step: the controller is compiled for the Cortex-M4F exactly as for the object
sizes (``-target thumb-linux-musleabihf -mcpu=cortex_m4+vfp4d16sp -O2``), linked statically with a
driver that feeds robot k the measurements it saw in a recorded SIL run
(``tests/data/sil_line_records.txt``), and run under ``qemu-arm -cpu max -singlestep -d
exec,nochain``: with one instruction per translation block and no block chaining, qemu logs one
line per executed instruction. The count is that of the runs with 100 and with 0 steps subtracted
(start-up and exit cancel), outside ``main`` (the driver's own loop), divided by 100: the
instructions of ``step`` and of every routine it calls (libm, and for ``double`` the soft-float
``__aeabi_d*`` routines: the FPv4-SP unit has no double precision). It is an *instruction count,
not cycles*: qemu is not cycle-accurate, and on the Cortex-M4 an instruction takes one cycle or
more (loads 2, branches 1 + refill, VDIV/VSQRT 14), plus any flash wait states of the part.
Thumb-2 code of the ARMv7E-M subset runs unchanged on qemu's ``max`` (ARMv8-A AArch32) core.

    python benchmarks/controller.py
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

import phsym as ph
from phsym.controller import cross_compile, elf_info

ROOT = Path(__file__).resolve().parents[1]

BENCH = r"""
#include <stdio.h>
#include <time.h>
#include "%(p)s.h"
int main(void)
{
    %(p)s_state s;
    %(p)s_measurement m = {{0.83, 0.17, 1.68}, {{0.1, 0.2}, {-0.3, 0.05}}};
    %(p)s_output u;
    struct timespec a, b;
    long k, n = 2000000;
    int bad = 0;
    double acc = 0;
    %(p)s_robot_2_init(&s);
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < n; ++k) {
        m.own[2] = (real)(1.5 + 1e-7 * (double)(k %% 1000));
        bad |= %(p)s_robot_2_step(&s, &m, (real)0.01, &u);
        acc += (double)u.u[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%%.1f %%d %%g\n",
           ((double)(b.tv_sec - a.tv_sec) * 1e9 + (double)(b.tv_nsec - a.tv_nsec)) / (double)n, bad, acc);
    return 0;
}
"""


DRIVER = r"""
#include <stdlib.h>
#include "%(p)s.h"
static const real REC[][7] = {
%(rows)s
};
int main(int argc, char **argv)
{
    %(p)s_state s;
    %(p)s_measurement m;
    %(p)s_output u;
    long k, n = argc > 1 ? atol(argv[1]) : 0;
    int bad = 0, i, j;
    const long n_rec = (long)(sizeof REC / sizeof REC[0]);
    %(p)s_%(robot)s_init(&s);
    for (k = 0; k < n; ++k) {
        const real *r = REC[k %% n_rec];
        for (i = 0; i < 3; ++i) {
            m.own[i] = r[i];
        }
        for (j = 0; j < %(P)s_MAX_NEIGHBOURS; ++j) {
            for (i = 0; i < 2; ++i) {
                m.nb[j][i] = r[3 + 2 * j + i];
            }
        }
        bad |= %(p)s_%(robot)s_step(&s, &m, (real)0.01, &u);
    }
    return bad;
}
"""


def _functions(exe: Path) -> tuple[np.ndarray, list[str]]:
    """Start addresses (Thumb bit cleared, sorted) and names of the functions of ``exe``."""
    out = subprocess.run(["readelf", "-sW", str(exe)], capture_output=True, text=True, check=True).stdout
    funcs = {}
    for line in out.splitlines():
        f = line.split()
        if len(f) >= 8 and f[3] == "FUNC" and int(f[2]) > 0:
            funcs.setdefault(int(f[1], 16) & ~1, f[7])
    addr = sorted(funcs)
    return np.array(addr), [funcs[a] for a in addr]


def _executed(exe: Path, steps: int, log: Path) -> Counter:
    """Instructions executed per function in a run of ``exe steps`` under qemu-arm."""
    subprocess.run(["qemu-arm", "-cpu", "max", "-singlestep", "-d", "exec,nochain", "-D", str(log),
                    str(exe), str(steps)], check=True, timeout=600)  # fmt: skip
    found = re.findall(r"^Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/", log.read_text(), re.M)
    pcs = np.array([int(m, 16) for m in found])
    addr, names = _functions(exe)
    idx = np.searchsorted(addr, pcs, side="right") - 1
    return Counter(names[i] if i >= 0 else "?" for i in idx)


def m4_instructions(robot: str, real: str, tmp: Path, steps: int = 100) -> dict:
    """Instructions one ``step`` of the line's ``robot`` executes as Cortex-M4F code (module doc)."""
    d = ROOT / "generated" / "controller" / "line"
    p = "line_controller"
    k = int(robot.rsplit("_", 1)[1]) - 1
    table = np.loadtxt(ROOT / "tests" / "data" / "sil_line_records.txt", comments="#")
    rows = table[table[:, 0] == k][:, 2:9]
    drv = tmp / f"m4_{robot}.c"
    text = ",\n".join("    {" + ", ".join(repr(float(v)) for v in r) + "}" for r in rows)
    drv.write_text(DRIVER % {"p": p, "P": p.upper(), "robot": robot, "rows": text})
    exe = tmp / f"m4_{robot}_{real}"
    target = ("-target", "thumb-linux-musleabihf", "-mcpu=cortex_m4+vfp4d16sp")
    cross_compile([drv, d / f"{p}.c"], exe, target=target, real=real, link=True, extra=(f"-I{d}",))
    base, run = _executed(exe, 0, tmp / "log0.txt"), _executed(exe, steps, tmp / "log1.txt")
    per = {f: (run[f] - base[f]) / steps for f in run if f != "main" and run[f] != base[f]}
    total = sum(per.values())
    own = per.get(f"{p}_{robot}_step", 0.0)
    top = dict(sorted(per.items(), key=lambda kv: -kv[1])[:6])
    return {
        "instructions_per_step": round(total, 1),
        "in_step_itself": round(own, 1),
        "in_called_routines": round(total - own, 1),
        "largest": {f: round(v, 1) for f, v in top.items()},
    }


def main() -> dict:
    out: dict = {}
    tmp = Path(tempfile.mkdtemp())
    for name in ("line", "triangle"):
        d = ROOT / "generated" / "controller" / name
        p = f"{name}_controller"
        for real in ("double", "float"):
            info = elf_info(cross_compile([d / f"{p}.c"], tmp / f"{p}_{real}.o", real=real))
            sizes = {k: info.size(k) for k in (".text", ".rodata", ".data", ".bss")}
            bench = tmp / f"bench_{name}.c"
            bench.write_text(BENCH % {"p": p})
            flags = ("-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L", f"-I{d}", "-lm")
            flags += ("-DPHSYM_REAL_FLOAT",) if real == "float" else ()
            exe = ph.compile_c(
                [bench, d / f"{p}.c", d / f"{p}.h"], f"bench_{p}_{real}", shared=False, flags=flags
            )
            ns = float(
                subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()[0]
            )
            out[f"{name}/{real}"] = {"cortex_m4f_bytes": sizes, "native_ns_per_step_robot_2": ns}
    if shutil.which("qemu-arm") and shutil.which("readelf"):
        for real in ("double", "float"):
            for robot in ("robot_1", "robot_2"):
                out[f"line/{real}/{robot}/cortex_m4f_qemu"] = m4_instructions(robot, real, tmp)
    else:
        out["cortex_m4f_qemu"] = "not measured: needs qemu-arm (Debian qemu-user) and readelf"
    return out


if __name__ == "__main__":
    print(json.dumps(main(), indent=1))
