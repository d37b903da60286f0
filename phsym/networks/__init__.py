"""Graph-templated networks (the layers, each a module: :mod:`.graph`, :mod:`.elements`,
:mod:`.network`, :mod:`.from_ph`, :mod:`.casadi_map`, :mod:`.c_code`, :mod:`.binding`; the proof
is :mod:`phsym.network_proof`): one kernel per node type and one per edge type, the topology as
run-time data.

A :class:`NetworkTemplate` declares what one agent (node) and one coupling (edge) do:

- node ``i``: ``x_i' = f_n(x_i, a_i, u_i, p)`` with the coupling input
  ``a_i = sum over edges j with head i of w_head(j) + sum over edges with tail i of w_tail(j)``,
  and the output ``y_i = h_n(x_i, u_i, p)`` that its edges see (no feed-through: ``h_n`` must
  not depend on ``a_i``); ``u_i`` are node ``i``'s external inputs (:attr:`NodeKernel.inputs`,
  none by default; a pH node type's ports other than the connecting one), network inputs
  ``<u>_<i>`` on the nodes chosen by ``inputs=`` and zero elsewhere;
- edge ``j`` from ``tail`` to ``head``: ``x_j' = f_e(x_j, y_head, y_tail, p)`` and the actions
  ``w_head(x_j, y_head, y_tail, p)``, ``w_tail(...)`` on its two nodes.

For a power-conserving ``(B kron I)`` interconnection ``w_tail = -w_head``. The total energy
is ``sum H_n(x_i) + sum H_e(x_j)``.

A :class:`Network` is a template on a :class:`Graph`. Its state is
``[x_node_1, ..., x_node_N, x_edge_1, ..., x_edge_M]``. Exports:

- :meth:`Network.assemble`: the unrolled symbolic :class:`~phsym.VectorField` (small N);
- :func:`network_casadi`: CasADi functions built with ``map`` over the kernels;
- :func:`generate_network_c` / :func:`load_network`: C99 whose size does not depend on N --
  the kernels, loops over the run-time edge list, the sparse Jacobian assembled from
  per-node / per-edge blocks, fixed-step RK4 / SDIRK3 / ROS34PW2 and an adaptive ROS34PW2,
  whose linear solves use the block lower-triangular part of the Jacobian (node blocks, edge
  blocks, edge <- node couplings): no N x N factorisation, no malloc;
- the exact structured Newton solve: a block LU of ``I - c J`` on the graph's pattern (each
  node and edge a block of its element type's state count), its minimum-degree order and fill
  computed once per graph and element types (:mod:`phsym._blockplan`), with an adaptive
  ROS34PW2 and a variable-order BDF on it (:meth:`CNetwork.integrate_exact`,
  :meth:`CNetwork.integrate_bdf`);
- for a network of pH element types, the Gonzalez discrete gradient
  (:meth:`CNetwork.simulate_dg`, :mod:`.discrete_gradient`): every element's discrete
  gradient in the network's effort form, the discrete energy balance to round-off.

With external inputs the exports are built from :attr:`NetworkTemplate.inputs_as_params`
(the inputs as per-node parameters): the CasADi ``f(x, u, p)`` maps ``u`` into them, and the C
integrators take a constant or zero-order-hold input as one parameter vector per hold segment
(:meth:`Network.run_vector`), so the generated C has no input argument.

The builds are cached in bounded LRU maps keyed on content (:attr:`NetworkTemplate.content_key`,
the graph and the element types), never on object identity: the generated library per
template, the CasADi export per template, graph and element types, the elimination plan per
graph and element types.
"""

from .binding import CNetwork, load_network
from .c_code import GeneratedNetworkC, generate_network_c
from .casadi_map import NetworkCasadi, network_casadi
from .elements import EdgeKernel, NetworkTemplate, NodeKernel
from .graph import Graph
from .network import Network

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
