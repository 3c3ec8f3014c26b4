"""Shared fixtures and settings of the suite.

- ``ros``: a RosHarness per test (own context, domain id and executor).
- ``--perturb-fits SPEC`` (or ``LFD_PERTURB_FITS=SPEC``) perturbs every model fit of the
  session, e.g. ``seed=1``, ``maxiter=-10``, ``jitter=1e-9`` (test/fit_perturbation.py): a
  check that no test depends on an optimiser's incidental result. Python subprocesses the
  tests start (``lfd fit``, the nodes) get the same perturbation through
  test/perturbed_subprocesses/sitecustomize.py on their PYTHONPATH. BLAS threads are
  perturbed from outside: ``OPENBLAS_NUM_THREADS=1`` against ``2``.
- The hypothesis profiles of the fuzz tests (``test/test_fuzz_*.py``). Profile ``ci``
  (loaded by default, so the suite is deterministic): derandomised (the same examples every
  run, from the test's own source), no example database, no deadline (one example spins
  nodes for a while; the node tests never assert timing), the health checks that flag slow
  data generation and function-scoped fixtures off (one node per test function is the
  point: the examples reuse it), and no shrinking (an example spins nodes for ~0.4 s, so
  shrinking a failure takes minutes; the first failing example is reported as drawn).
  ``HYPOTHESIS_PROFILE=explore`` draws new random examples (more of them) for a fuzzing
  session by hand; ``HYPOTHESIS_PROFILE=shrink`` runs only the drawn examples and shrinks a
  failure to its minimal example.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from fit_perturbation import PERTURB_ENV, FitPerturbation, PerturbationError, perturb_fits
from hypothesis import HealthCheck, Phase, settings

pytest_plugins = ["lfd_ros.nodes.pytest_plugin"]

#: Folder whose sitecustomize.py perturbs the fits of Python subprocesses.
SUBPROCESS_SITE = Path(__file__).parent / "perturbed_subprocesses"
_PERTURBATION = pytest.StashKey[FitPerturbation]()


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--perturb-fits", default=None, metavar="SPEC",
                     help="perturb model fits, e.g. 'seed=1,maxiter=-10,jitter=1e-9' "
                          f"(default: ${PERTURB_ENV}; see test/fit_perturbation.py)")


def pytest_configure(config: pytest.Config) -> None:
    spec = config.getoption("--perturb-fits")
    if spec is None:
        spec = os.environ.get(PERTURB_ENV, "")
    try:
        perturbation = FitPerturbation.parse(spec)
    except PerturbationError as err:
        raise pytest.UsageError(f"--perturb-fits: {err}") from None
    config.stash[_PERTURBATION] = perturbation
    if perturbation:
        perturb_fits(perturbation)
        os.environ[PERTURB_ENV] = spec
        os.environ["PYTHONPATH"] = os.pathsep.join(
            filter(None, [str(SUBPROCESS_SITE), os.environ.get("PYTHONPATH")]))


def pytest_report_header(config: pytest.Config) -> str:
    perturbation = config.stash.get(_PERTURBATION, FitPerturbation())
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    return f"fits perturbed: {perturbation or 'no'}; OPENBLAS_NUM_THREADS={threads}"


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
