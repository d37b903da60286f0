"""phsym: symbolic port-Hamiltonian modelling, composition and verification.

The pipeline is one-way: declare (:class:`PHSystem`) -> compose (:func:`interconnect`,
:func:`add_damper`, :func:`network`, :func:`substitute`, :func:`change_coordinates`) ->
verify (:func:`verify`, :func:`verify_dynamics`, :func:`verify_match`, :func:`match`) ->
export (:func:`to_casadi`, :func:`generate_c`) -> simulate (:func:`simulate`).
"""

import logging as _logging

from .build import SIMULATION_FLAGS, STRICT_FLAGS, CompileError, compile_c
from .casadi_export import CasadiModel, ExportError, sympy_to_casadi, to_casadi
from .codegen import CIntegrator, GeneratedC, generate_c, load
from .compose import (
    CoordinateChange,
    Coupling,
    Damping,
    Derivation,
    Interconnection,
    Renaming,
    Substitution,
    add_damper,
    change_coordinates,
    interconnect,
    rename,
    substitute,
)
from .control import to_control
from .controller import (
    CompiledController,
    Controller,
    DiscreteGradient,
    ExactLinear,
    GeneratedController,
    ImplicitEuler,
    generate_controller_c,
)
from .errors import GraphError, ModelError, PHSymError, PHSymTypeError, PHSymWarning, PortError
from .fmu import FMUExport, export_fmu
from .graphs import incidence_matrix, is_connected, line_incidence, ring_incidence
from .information import check_information_pattern, information_violations
from .inputs import InputError, Samples
from .network_proof import network, ph_template, verify_network  # networks.from_ph, the proof
from .results import Certificate, CheckResult, Status, VerificationResult
from .simulate import (
    CBDF,
    CFixedStep,
    CRosenbrock,
    Cvodes,
    Idas,
    IntegratorError,
    SimulationResult,
    integrator,
    simulate,
)
from .sweeps import SweepError, case_id, grid, seeds, sweep
from .system import PHSystem, Port
from .templated import (
    CNetwork,
    EdgeKernel,
    Graph,
    Network,
    NetworkCasadi,
    NetworkTemplate,
    NodeKernel,
    generate_network_c,
    load_network,
    network_casadi,
)
from .vector_field import VectorField
from .verify import match, verify, verify_dynamics, verify_match

__all__ = [
    "CBDF",
    "SIMULATION_FLAGS",
    "STRICT_FLAGS",
    "CFixedStep",
    "CIntegrator",
    "CNetwork",
    "CRosenbrock",
    "CasadiModel",
    "Certificate",
    "CheckResult",
    "CompileError",
    "CompiledController",
    "Controller",
    "CoordinateChange",
    "Coupling",
    "Cvodes",
    "Damping",
    "Derivation",
    "DiscreteGradient",
    "EdgeKernel",
    "ExactLinear",
    "ExportError",
    "FMUExport",
    "GeneratedC",
    "GeneratedController",
    "Graph",
    "GraphError",
    "Idas",
    "ImplicitEuler",
    "InputError",
    "IntegratorError",
    "Interconnection",
    "ModelError",
    "Network",
    "NetworkCasadi",
    "NetworkTemplate",
    "NodeKernel",
    "PHSymError",
    "PHSymTypeError",
    "PHSymWarning",
    "PHSystem",
    "Port",
    "PortError",
    "Renaming",
    "Samples",
    "SimulationResult",
    "Status",
    "Substitution",
    "SweepError",
    "VectorField",
    "VerificationResult",
    "add_damper",
    "case_id",
    "change_coordinates",
    "check_information_pattern",
    "compile_c",
    "export_fmu",
    "generate_c",
    "generate_controller_c",
    "generate_network_c",
    "grid",
    "incidence_matrix",
    "information_violations",
    "integrator",
    "interconnect",
    "is_connected",
    "line_incidence",
    "load",
    "load_network",
    "match",
    "network",
    "network_casadi",
    "ph_template",
    "rename",
    "ring_incidence",
    "seeds",
    "simulate",
    "substitute",
    "sweep",
    "sympy_to_casadi",
    "to_casadi",
    "to_control",
    "verify",
    "verify_dynamics",
    "verify_match",
    "verify_network",
]

__version__ = "0.1.0"

# library code logs to the "phsym" logger; applications (the phsym command) configure it
_logging.getLogger("phsym").addHandler(_logging.NullHandler())
