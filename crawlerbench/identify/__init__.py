"""Model identification from logged runs: traction-curve fit, model validation, CAN trace replay.

Inputs are run directories written by ``crawlerbench run`` (record.json + signals.csv + trace.log);
outputs are numbers with uncertainty, Fig. 9 / Fig. 10 style plots and a profile fragment.
"""

from .fit import FitOptions, WheelFit, fit_runs, identifiable_quantities
from .fragment import profile_fragment
from .rundata import RunData, RunDataError, load_run
from .validate import ValidationResult, validate_run

__all__ = [
    "FitOptions",
    "RunData",
    "RunDataError",
    "ValidationResult",
    "WheelFit",
    "fit_runs",
    "identifiable_quantities",
    "load_run",
    "profile_fragment",
    "validate_run",
]
