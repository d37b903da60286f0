"""phsym: symbolic port-Hamiltonian modelling, composition and verification.

The pipeline is one-way: declare (:class:`PHSystem`) -> compose (:func:`interconnect`,
:func:`add_damper`, :func:`network`, :func:`substitute`, :func:`change_coordinates`) ->
verify (:func:`verify`, :func:`verify_dynamics`, :func:`verify_match`, :func:`match`).
"""

from .compose import (
    Coupling,
    Derivation,
    add_damper,
    change_coordinates,
    interconnect,
    network,
    rename,
    substitute,
)
from .errors import GraphError, ModelError, PHSymError, PHSymTypeError, PHSymWarning, PortError
from .graphs import incidence_matrix, is_connected, line_incidence, ring_incidence
from .results import Certificate, CheckResult, Status, VerificationResult
from .system import PHSystem, Port
from .verify import match, verify, verify_dynamics, verify_match

__all__ = [
    "Certificate",
    "CheckResult",
    "Coupling",
    "Derivation",
    "GraphError",
    "ModelError",
    "PHSymError",
    "PHSymTypeError",
    "PHSymWarning",
    "PHSystem",
    "Port",
    "PortError",
    "Status",
    "VerificationResult",
    "add_damper",
    "change_coordinates",
    "incidence_matrix",
    "interconnect",
    "is_connected",
    "line_incidence",
    "match",
    "network",
    "rename",
    "ring_incidence",
    "substitute",
    "verify",
    "verify_dynamics",
    "verify_match",
]

__version__ = "0.1.0"
