"""Configuration: profile and scenario schemas, YAML loading, built-in lookup."""

from .errors import ConfigError
from .loader import (
    DEFAULT_PROFILE,
    Loaded,
    builtin_names,
    check_files,
    load_profile,
    load_scenario,
    resolve,
)
from .profile import SETUP_NAMES, Profile, Setup
from .run_options import check_run, pair_problems
from .scenario import Scenario

__all__ = [
    "DEFAULT_PROFILE",
    "SETUP_NAMES",
    "ConfigError",
    "Loaded",
    "Profile",
    "Scenario",
    "Setup",
    "builtin_names",
    "check_files",
    "check_run",
    "load_profile",
    "load_scenario",
    "pair_problems",
    "resolve",
]
