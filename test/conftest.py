"""Shared fixtures: ``ros`` (a RosHarness per test: own context, domain id and executor),
and the hypothesis profiles of the fuzz tests (``test/test_fuzz_*.py``).

Profile ``ci`` (loaded by default, so the suite is deterministic): derandomised (the same
examples every run, from the test's own source), no example database, no deadline (one
example spins nodes for a while; the node tests never assert timing), and the health checks
that flag slow data generation and function-scoped fixtures off (one node per test function
is the point: the examples reuse it), and no shrinking (an example spins nodes for ~0.4 s,
so shrinking a failure takes minutes; the first failing example is reported as drawn).
``HYPOTHESIS_PROFILE=explore`` draws new random examples (more of them) for a fuzzing
session by hand; ``HYPOTHESIS_PROFILE=shrink`` runs only the drawn examples (not the
explicit ``@example`` ones, which fail first on a known bug) and shrinks a failure to its
minimal example.
"""

import os

from hypothesis import HealthCheck, Phase, settings

pytest_plugins = ["lfd_ros.nodes.pytest_plugin"]

_RELAXED = [HealthCheck.too_slow, HealthCheck.data_too_large,
            HealthCheck.function_scoped_fixture, HealthCheck.large_base_example]
settings.register_profile("ci", derandomize=True, database=None, deadline=None,
                          suppress_health_check=_RELAXED, print_blob=True,
                          phases=(Phase.explicit, Phase.generate))
settings.register_profile("explore", derandomize=False, database=None, deadline=None,
                          suppress_health_check=_RELAXED, max_examples=500)
settings.register_profile("shrink", derandomize=True, database=None, deadline=None,
                          suppress_health_check=_RELAXED,
                          phases=(Phase.generate, Phase.shrink))
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
