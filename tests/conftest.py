"""Test configuration: seeded hypothesis profiles.

``default`` (the README's test command) is short; ``ci`` is the long profile run by
``.ci/run`` with ``HYPOTHESIS_PROFILE=ci``. Both are derandomized: the same cases every run.
"""

import json
import os

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "default", max_examples=20, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "ci", max_examples=200, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


@pytest.fixture(autouse=True)
def _every_summary_is_valid(monkeypatch):
    """Every summary.json document the pipeline builds during a test (``phsym simulate``,
    ``reproduce``, ...) is validated against models/schemas/summary.schema.json as written."""
    import phsym.models.scenario
    from phsym.models.summary_schema import validate

    build = phsym.models.scenario.summary

    def checked(run):
        doc = build(run)
        validate(json.loads(json.dumps(doc)))
        return doc

    monkeypatch.setattr(phsym.models.scenario, "summary", checked)


@pytest.fixture
def fmpy_callbacks():
    """FMI 2.0 callbacks of a test's own for FMPy's FMU2Slave.instantiate, alive for the whole
    test, and the list of messages they log (through FMPy's native logger proxy, which formats
    the FMU's variadic message). FMPy's default callbacks must not be used: the proxy keeps one
    global logger, which a finished ``simulate_fmu(logger=...)`` leaves dangling for them (a
    later FMU's log message then crashes the process)."""
    import ctypes

    pytest.importorskip("fmpy")
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )
    from fmpy.logging import addLoggerProxy
    from fmpy.simulation import calloc, free

    msgs: list[bytes] = []
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: msgs.append(msg))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(ctypes.byref(callbacks))
    return callbacks, msgs
