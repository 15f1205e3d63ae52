"""Calibration: fit a profile's bounded estimates to facts (targets files) or to logged runs."""

from .evaluate import Evaluation, Evaluator, TargetResult
from .fit import FitReport, fit
from .logged import RunEvaluator
from .parameters import Parameter, all_parameters, select_parameters, with_values
from .targets import TargetFile, load_targets

__all__ = [
    "Evaluation", "Evaluator", "FitReport", "Parameter", "RunEvaluator", "TargetFile", "TargetResult",
    "all_parameters", "fit", "load_targets", "select_parameters", "with_values",
]
