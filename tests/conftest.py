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
