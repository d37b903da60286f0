"""Graph-templated networks: the names of :mod:`phsym.networks`, re-exported where they used
to live (the layers are the modules of :mod:`phsym.networks`)."""

from .networks import (
    CNetwork,
    EdgeKernel,
    GeneratedNetworkC,
    Graph,
    Network,
    NetworkCasadi,
    NetworkTemplate,
    NodeKernel,
    generate_network_c,
    load_network,
    network_casadi,
)

__all__ = [
    "CNetwork",
    "EdgeKernel",
    "GeneratedNetworkC",
    "Graph",
    "Network",
    "NetworkCasadi",
    "NetworkTemplate",
    "NodeKernel",
    "generate_network_c",
    "load_network",
    "network_casadi",
]
