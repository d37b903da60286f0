"""The generated C of the Section IV closed loops under sanitizers, at -O0 and -O2, twice.

Issue 7, item 2: clean under -fsanitize=address,undefined; two runs bit-identical; -O0 and
-O2 agree to 1e-12 (relative, on every printed number).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import phsym as ph

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is needed for the sanitizers")

BASE = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
SAN = ("-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined", "-fno-sanitize-recover=all")


def build(name: str, flags, cache: Path) -> Path:
    d = ROOT / "generated" / name
    srcs = [d / f"paper_{name}_main.c", d / f"paper_{name}.c", d / f"paper_{name}_kernels.c"]
    return ph.compile_c(srcs, f"paper_{name}_main", shared=False, flags=(*BASE, *flags), cache_dir=cache)


def run(exe: Path, *args: str) -> str:
    out = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "runtime error" not in out.stderr and "AddressSanitizer" not in out.stderr, out.stderr
    return out.stdout


@pytest.mark.parametrize("name", ["line", pytest.param("triangle", marks=pytest.mark.slow)])  # 10 s each
@pytest.mark.parametrize("method", ["implicit", "rk4"])
def test_sanitizers_clean(name, method, tmp_path):
    exe = build(name, SAN, tmp_path)
    dt = "0.001" if method == "implicit" else "0.0002"  # RK4 within its stability limit
    run(exe, method, dt, "2", "500")


@pytest.mark.parametrize("name", ["line", "triangle"])
def test_bit_identical_and_optimisation_independent(name, tmp_path):
    o2 = build(name, ("-O2",), tmp_path)
    o0 = build(name, ("-O0",), tmp_path)
    a = run(o2, "implicit", "0.001", "5", "250")
    assert a == run(o2, "implicit", "0.001", "5", "250")  # bit-identical reruns
    b = run(o0, "implicit", "0.001", "5", "250")
    va = np.array([[float(v) for v in r.split(",")] for r in a.splitlines()[1:]])
    vb = np.array([[float(v) for v in r.split(",")] for r in b.splitlines()[1:]])
    assert va.shape == vb.shape and va.shape[0] == 21
    assert np.all(np.abs(va - vb) <= 1e-12 * np.maximum(1.0, np.abs(va)))


def _network_input(n: int) -> str:
    """A ring of n robots near the Section IV operating point, as the network main reads it."""
    from phsym.models.formation import formation_template
    from phsym.models.section_iv import table_values

    net = formation_template("24").on(ph.Graph.ring(n))
    vals = {s.name: float(v) for s, v in table_values().items()}
    p = net.param_vector({s.name: vals[s.name] for s in net.params})
    x0 = np.random.default_rng(n).normal(size=net.n) * 0.1
    g = net.graph
    text = f"{g.n_nodes} {g.n_edges}\n" + "".join(f"{h} {t}\n" for h, t in zip(g.head, g.tail, strict=True))
    return text + " ".join(repr(float(v)) for v in (*p, *x0)) + "\n"


def build_network(flags, cache: Path) -> Path:
    d = ROOT / "generated" / "network"
    srcs = [d / "formation_24_main.c", d / "formation_24.c", d / "formation_24_kernels.c"]
    return ph.compile_c(srcs, "formation_24_main", shared=False, flags=(*BASE, *flags), cache_dir=cache)


@pytest.mark.parametrize("method", ["implicit", "rk4"])
def test_network_c_sanitizers_clean_and_deterministic(method, tmp_path):
    """The templated network C on a ring of 50: sanitizer-clean, bit-identical reruns, and
    -O0 / -O2 agree to 1e-12."""
    text = _network_input(50)
    dt = "0.001" if method == "implicit" else "0.0002"
    args = (method, dt, "1", "250")

    def go(exe):
        out = subprocess.run([str(exe), *args], input=text, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        assert "runtime error" not in out.stderr and "AddressSanitizer" not in out.stderr, out.stderr
        return out.stdout

    go(build_network(SAN, tmp_path))
    o2 = build_network(("-O2",), tmp_path)
    a = go(o2)
    assert a == go(o2)
    va = np.array([[float(v) for v in r.split(",")] for r in a.splitlines()[1:]])
    vb = np.array(
        [[float(v) for v in r.split(",")] for r in go(build_network(("-O0",), tmp_path)).splitlines()[1:]]
    )
    assert va.shape == vb.shape and va.shape[0] == round(1 / float(dt)) // 250 + 1
    assert np.all(np.abs(va - vb) <= 1e-12 * np.maximum(1.0, np.abs(va)))
