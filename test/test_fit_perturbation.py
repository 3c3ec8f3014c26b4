"""The fit perturbation of ``--perturb-fits`` (test/fit_perturbation.py): its specification,
and that it reaches the fits of a Python subprocess (where it is applied alone, whatever
perturbation this test run has)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fit_perturbation import PERTURB_ENV, FitPerturbation, PerturbationError

SITE = Path(__file__).parent / "perturbed_subprocesses"

#: Fits in a subprocess: GMM means and SEDS iterations, as JSON on stdout.
FITS = """
import json, warnings
import numpy as np
from lfd_ros.data.demonstration import Demonstration
from lfd_ros.models.gmm import GaussianMixture
from lfd_ros.models.seds import SEDS
warnings.simplefilter("ignore")
x = np.random.default_rng(0).standard_normal((300, 2))
means = {seed: GaussianMixture(3, random_state=seed).fit(x).means_.tolist() for seed in (0, 1)}
gmm = GaussianMixture(3, random_state=0)
gmm.fit(x)
t = np.linspace(0.0, 2.0, 100)
reaches = [Demonstration(t, np.outer(1 - t / 2, [3.0, 1.0 + m]) + np.outer(np.sin(np.pi * t / 2),
           [0.0, 0.6])) for m in range(2)]
seds = SEDS(2, max_iter=12, tol=0.0).fit(reaches)
print(json.dumps({"means": means, "seed_after": gmm.random_state, "seds_iterations": seds.n_iter_,
                  "seds_max_iter": seds.max_iter}))
"""


def fits(spec: str) -> dict:
    env = {key: value for key, value in os.environ.items()
           if key not in (PERTURB_ENV, "PYTHONPATH")}
    if spec:
        env.update({PERTURB_ENV: spec, "PYTHONPATH": str(SITE)})
    done = subprocess.run([sys.executable, "-c", FITS], env=env, capture_output=True,
                          text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_the_specification_is_parsed_and_bad_ones_name_the_key() -> None:
    perturbation = FitPerturbation.parse(" seed=2, maxiter=-10,jitter=1e-9 ")
    assert perturbation == FitPerturbation(seed=2, maxiter_percent=-10.0, jitter=1e-9)
    assert not FitPerturbation.parse("") and perturbation
    with pytest.raises(PerturbationError, match="unknown key 'iterations'"):
        FitPerturbation.parse("iterations=5")
    with pytest.raises(PerturbationError, match="seed needs a int, got 'one'"):
        FitPerturbation.parse("seed=one")


def test_iteration_limits_change_by_the_percentage_except_small_or_invalid_ones() -> None:
    fewer = FitPerturbation(maxiter_percent=-10.0)
    assert fewer.limit(1000) == 900 and fewer.limit(60) == 54
    assert fewer.limit(9) == 9  # tests force a non-converged fit with a tiny limit
    assert fewer.limit(1.5) == 1.5 and fewer.limit(True) is True and fewer.limit(-3) == -3


def test_a_subprocess_fits_with_the_perturbation() -> None:
    plain = fits("")
    shifted = fits("seed=1")
    # seed 0 there is seed 1 here; the model still says 0 afterwards.
    assert shifted["means"]["0"] == plain["means"]["1"] != plain["means"]["0"]
    assert shifted["seed_after"] == plain["seed_after"] == 0
    halved = fits("maxiter=-50")
    # L-BFGS-B stops at 6 iterations instead of 12 (it takes 18 to 40 on this problem,
    # from seeds 0 and 1, to converge); the model still says 12.
    assert halved["seds_iterations"] <= 6 < plain["seds_iterations"] <= 12
    assert halved["seds_max_iter"] == 12
    jittered = fits("jitter=1e-6")
    assert jittered["means"]["0"] != plain["means"]["0"]
    np.testing.assert_allclose(jittered["means"]["0"], plain["means"]["0"], atol=1e-3)
