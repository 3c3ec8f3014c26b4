"""Perturb the model fits of a Python subprocess started by a test run with
``--perturb-fits`` (test/conftest.py puts this folder on its PYTHONPATH and sets
``LFD_PERTURB_FITS``; Python imports ``sitecustomize`` at start-up). A bad specification
has already been refused by the test run; a Python without lfd_ros has no fits to
perturb and is left alone."""

import importlib.util
import os
import sys

if os.environ.get("LFD_PERTURB_FITS") and importlib.util.find_spec("lfd_ros") is not None:
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from fit_perturbation import FitPerturbation, perturb_fits

    sys.path.pop(0)
    perturb_fits(FitPerturbation.parse(os.environ["LFD_PERTURB_FITS"]))
