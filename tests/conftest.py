"""Hypothesis profiles of the invariant suite (tests/test_invariants.py).

``ci`` (the default): a fixed, derandomised set of examples, so that a run is
reproducible; ``fuzz`` (``pytest --hypothesis-profile=fuzz``): many fresh ones.
"""

from hypothesis import HealthCheck, settings

settings.register_profile("ci", max_examples=25, deadline=None, derandomize=True, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("fuzz", max_examples=400, deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci")
