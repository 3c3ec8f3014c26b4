"""Shared fixtures: ``ros`` (a RosHarness per test: own context, domain id and executor).

``--perturb-fits SPEC`` (or ``LFD_PERTURB_FITS=SPEC``) perturbs every model fit of the
session, e.g. ``seed=1``, ``maxiter=-10``, ``jitter=1e-9`` (test/fit_perturbation.py): a
check that no test depends on an optimiser's incidental result. Python subprocesses the
tests start (``lfd fit``, the nodes) get the same perturbation through
test/perturbed_subprocesses/sitecustomize.py on their PYTHONPATH. BLAS threads are
perturbed from outside: ``OPENBLAS_NUM_THREADS=1`` against ``2``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from fit_perturbation import PERTURB_ENV, FitPerturbation, PerturbationError, perturb_fits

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
