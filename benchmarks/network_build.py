"""Benchmark (issue 13): a networkx graph of 10,000 nodes to a templated network, through the
public ``ph.network``, and its proof (``ph.verify``, once per element type, so independent of N).

For each graph (a path, a star, a random tree and a Barabasi-Albert graph with m = 2), the
best of three wall times of ``ph.network(G, nodes=mass, edges=spring, node_port="force",
edge_port="in")`` and of ``ph.verify`` on the result (and its first call, which proves
the types; later calls in the process are cached); the issue's target is under 1 s for
the network. The machine's load (``os.getloadavg``) is recorded beside the figures.

    python benchmarks/network_build.py [--n 10000] [--out benchmarks/results]

writes network_build.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _best(fn, repeats: int = 3) -> tuple[float, float, object]:
    """(first, best, result) of ``repeats`` calls: the first call pays the per-type proof,
    later ones find it in the process's content-keyed cache."""
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return times[0], min(times), out


def rows(n: int) -> list[dict]:
    import networkx as nx

    import phsym as ph
    from phsym.models.components import mass, spring

    graphs = {
        "path": nx.path_graph(n),
        "star": nx.star_graph(n - 1),
        "random_tree": nx.random_labeled_tree(n, seed=0),
        "barabasi_albert_m2": nx.barabasi_albert_graph(n, 2, seed=0),
    }
    agent, coupling = mass("m"), spring("s")
    out = []
    for name, G in graphs.items():
        _, t_net, net = _best(lambda G=G: ph.network(G, agent, coupling, "force", "in", shared=True))
        first_ver, t_ver, res = _best(lambda net=net: ph.verify(net))
        out.append(
            {
                "graph": name,
                "nodes": G.number_of_nodes(),
                "edges": G.number_of_edges(),
                "network_seconds": t_net,
                "verify_first_call_seconds": first_ver,
                "verify_seconds": t_ver,
                "verdict": res.status.value,
                "states": net.n,
            }
        )
        print(
            f"{name:>20}: N = {G.number_of_nodes()}, M = {G.number_of_edges()}: network {t_net:.3f} s, "
            f"verify {first_ver:.3f} s first, {t_ver:.3f} s cached ({res.status.value})"
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--out", type=Path, default=HERE / "results")
    a = ap.parse_args()
    load = os.getloadavg()
    data = {
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}",
        "load_average_before": load,
        "rows": rows(a.n),
        "load_average_after": os.getloadavg(),
        "target": "network under 1 s at N = 10,000 (issue 13)",
    }
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "network_build.json").write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {a.out / 'network_build.json'}")


if __name__ == "__main__":
    main()
