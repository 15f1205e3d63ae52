"""Reading a run directory (record.json + signals.csv) together with the profile and scenario it ran.

Every problem is a ``RunDataError`` with one line naming the file and what was expected, so the
commands can show it without a traceback.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import ConfigError, Profile, Scenario, load_profile, load_scenario
from ..errors import InputError
from ..model.params import PlantParams, plant_params
from ..model.surface import SurfaceSchedule
from ..runtime.signals import SIGNAL_COLUMNS

MIN_ROWS = 10  # fewer cycles than this is no data to identify or validate anything from


class RunDataError(InputError, ValueError):
    """A run directory that cannot be used; the message is one line."""


@dataclass
class RunData:
    """One logged run: its record, its signals (one float array per column) and what it ran on."""

    path: Path
    record: dict
    signals: dict[str, np.ndarray]
    profile: Profile
    profile_path: str
    scenario: Scenario
    setup: str
    warnings: list[str] = field(default_factory=list)

    @property
    def driven(self) -> tuple[bool, bool, bool]:
        d = self.profile.setup(self.setup).driven
        return (1 in d, 2 in d, 3 in d)

    @property
    def n(self) -> int:
        return int(self.signals["t_s"].size)

    def params(self, profile: Profile | None = None) -> PlantParams:
        """Plant parameters of this run (optionally with another profile, e.g. ``validate --profile``)."""
        return plant_params(profile or self.profile, self.setup, self.scenario)

    def wheel(self, field_name: str) -> np.ndarray:
        """(n, 3) array of a per-wheel column (speed_rad_s, torque_meas_nm, ...)."""
        return np.stack([self.signals[f"wheel{w}_{field_name}"] for w in (1, 2, 3)], axis=-1)

    def xi(self, t_s: np.ndarray, theta_rad: np.ndarray) -> np.ndarray:
        """The scenario's surface scale ξ (n, 3) at the logged times and angles."""
        sched = SurfaceSchedule.from_surfaces([self.scenario.surface])
        return np.stack([sched.evaluate(float(t), np.array([th]))[0] for t, th in zip(t_s, theta_rad, strict=True)])


def _load_doc(entry: object, fallback_name: object, kind: str, run: Path, warnings: list[str]):
    """The profile/scenario the record names: its recorded path if still there, else the built-in name."""
    loader = load_profile if kind == "profile" else load_scenario
    path = entry.get("path") if isinstance(entry, dict) else None
    name = entry.get("name") if isinstance(entry, dict) else None
    name = name or fallback_name
    if path and Path(path).is_file():
        loaded = loader(path)
        sha = entry.get("sha256") if isinstance(entry, dict) else None
        if sha and sha != loaded.sha256:
            warnings.append(f"{run}: the {kind} {path} changed since the run (sha256 differs): using it as it is now")
        return loaded
    if not name:
        raise RunDataError(f"{run / 'record.json'}: {kind}: expected a name or path of the run's {kind}, found none")
    if path:
        warnings.append(f"{run}: the run's {kind} file {path} is gone: using the built-in {kind} {name!r}")
    return loader(str(name))


def load_run(run_dir: str | Path, profile: str | None = None) -> RunData:
    """Read RUN_DIR; ``profile`` (a name or path) replaces the profile the record names."""
    run = Path(run_dir)
    if not run.is_dir():
        raise RunDataError(f"{run}: expected a run directory written by `crawlerbench run`, found no such directory")
    sig_path, rec_path = run / "signals.csv", run / "record.json"
    if not sig_path.is_file():
        raise RunDataError(f"{run}: expected signals.csv in the run directory (written by `crawlerbench run`), "
                           "found none")
    if not rec_path.is_file():
        raise RunDataError(f"{run}: expected record.json in the run directory (written by `crawlerbench run`), "
                           "found none")
    try:
        record = json.loads(rec_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunDataError(f"{rec_path}: expected a JSON trial record, found unreadable content ({exc})") from None
    if not isinstance(record, dict):
        raise RunDataError(f"{rec_path}: expected a JSON object, found {type(record).__name__}")
    signals = _read_signals(sig_path)
    warnings: list[str] = []
    try:
        prof_l = load_profile(profile) if profile else _load_doc(record.get("profile"), None, "profile", run, warnings)
        scen_l = _load_doc(record.get("scenario_file"), record.get("scenario"), "scenario", run, warnings)
    except ConfigError as exc:
        raise RunDataError("; ".join(exc.problems)) from None
    setup = record.get("setup")
    if setup not in prof_l.doc.setups:
        raise RunDataError(f"{rec_path}: setup: expected one of {', '.join(prof_l.doc.setups)}, found {setup!r}")
    return RunData(path=run, record=record, signals=signals, profile=prof_l.doc, profile_path=prof_l.path,
                   scenario=scen_l.doc, setup=str(setup), warnings=warnings)


def _read_signals(path: Path) -> dict[str, np.ndarray]:
    try:
        with path.open(encoding="utf-8") as fh:
            header = fh.readline().strip().split(",")
    except (OSError, UnicodeDecodeError) as exc:
        raise RunDataError(f"{path}: cannot read: {exc}") from None
    missing = [c for c in SIGNAL_COLUMNS if c not in header]
    if missing:
        raise RunDataError(f"{path}: expected the signals.csv columns of runtime/signals.py, found no "
                           f"{', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}")
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise RunDataError(f"{path}: expected numbers in every row, found {exc}") from None
    if data.shape[0] < MIN_ROWS or data.shape[1] != len(header):
        raise RunDataError(f"{path}: expected at least {MIN_ROWS} rows of {len(header)} columns, "
                           f"found {data.shape[0]} rows")
    out = {name: data[:, i] for i, name in enumerate(header)}
    t = out["t_s"]
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise RunDataError(f"{path}: t_s: expected strictly increasing finite times, found otherwise")
    return out
