"""Each robot's controller of law (24) (generated/controller/): Cortex-M4F object sizes (zig cc,
-O2, both real types) and the native time per step (a C loop, no Python in the timing).

    python benchmarks/controller.py
"""

from __future__ import annotations

import json
import subprocess
import tempfile
from pathlib import Path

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
    return out


if __name__ == "__main__":
    print(json.dumps(main(), indent=1))
