"""Test configuration: seeded hypothesis profiles.

``default`` (the README's test command) is short; ``ci`` is the long profile run by
``.ci/run`` with ``HYPOTHESIS_PROFILE=ci``. Both are derandomized: the same cases every run.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "default", max_examples=20, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "ci", max_examples=200, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
