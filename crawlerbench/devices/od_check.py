"""Check a vendor's EDS/DCF against what the master assumes (``protocol/od_table.py``), before enabling.

A profile names the file in ``can.drive.od_file`` (relative to the profile, or absolute); ``--od FILE``
on run / trial / probe / commission overrides it. Every object the bench reads, writes or maps must be
in the file with the data type it assumes, an access that allows what it does, PDO-mappable where it
maps it, and a value range that holds every value it sends (0x60C2:01: the loop period in ms). Each
mismatch is one line ``FILE: 0xIIII:SS name: expected ..., found ...``; the commands exit 2 before any
drive is enabled (before the bus is opened).
"""

from __future__ import annotations

from pathlib import Path

from canopen.objectdictionary import ObjectDictionary, ODVariable, import_od

from ..config.errors import ConfigError
from ..config.profile import Profile
from ..protocol import objects as o
from ..protocol.od_table import ASSUMED, DATA_TYPE_NAMES, INTERPOLATION_PERIOD_MS, READABLE, WRITABLE, Assumed


def load_od_file(path: Path, node_id: int | None = None) -> ObjectDictionary:
    """canopen's EDS/DCF import, with a one-line ConfigError for a file it cannot read."""
    if not path.is_file():
        raise ConfigError([f"{path}: object dictionary file not found"])
    try:
        return import_od(str(path), node_id)
    except Exception as exc:  # canopen raises configparser, ValueError, KeyError... for a bad file
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise ConfigError([f"{path}: cannot read as an EDS/DCF: {text[:200]}"]) from None


def od_file_for(profile: Profile, profile_path: str | Path | None, option: str | Path | None) -> Path | None:
    """``--od`` first, else ``can.drive.od_file`` (relative to the profile's folder), else None."""
    if option is not None:
        return Path(option).expanduser()
    named = profile.can.drive.od_file
    if named is None:
        return None
    p = Path(named).expanduser()
    if not p.is_absolute() and profile_path is not None:
        p = Path(profile_path).parent / p
    return p


def _variable(od: ObjectDictionary, index: int, sub: int) -> ODVariable | None:
    try:
        obj = od[index]
    except KeyError:
        return None
    if isinstance(obj, ODVariable):
        return obj if sub == 0 else None
    try:
        return obj[sub]
    except KeyError:
        return None


def _type_name(code: int | None) -> str:
    return DATA_TYPE_NAMES.get(code, f"0x{code:04X}") if code is not None else "none"


def _row_problems(row: Assumed, var: ODVariable, sends: tuple[int, int] | None) -> list[str]:
    """What is wrong with one object of the file, for one row of the master's assumptions."""
    found: list[str] = []
    if var.data_type != row.data_type:
        found.append(f"data type {_type_name(row.data_type)}, found {_type_name(var.data_type)}")
    access = (var.access_type or "").lower()
    if row.read and access not in READABLE:
        found.append(f"readable (the bench reads it), found access {access or 'none'}")
    if row.write and access not in WRITABLE:
        found.append(f"writable (the bench writes it), found access {access or 'none'}")
    if row.mapped and not var.pdo_mappable:
        found.append(f"PDO-mappable (the bench maps it into a {row.mapped.upper()}), found not mappable")
    if sends is not None:
        low, high = sends
        if (var.min is not None and low < var.min) or (var.max is not None and high > var.max):
            what = f"{low}" if low == high else f"{low}..{high}"
            found.append(f"a range holding {what} (the bench sends it), found {var.min}..{var.max}")
    return found


def check_od(od: ObjectDictionary, name: str, sends: dict[tuple[int, int], tuple[int, int]] | None = None
             ) -> list[str]:
    """One line per mismatch between ``od`` and the master's assumptions; ``sends`` overrides a row's
    range with the values this run sends (index, sub) -> (low, high)."""
    sends = sends or {}
    problems: list[str] = []
    for row in ASSUMED:
        var = _variable(od, row.index, row.sub)
        if var is None:
            if not row.optional:
                problems.append(f"{name}: {row.where} {row.name}: expected in the object dictionary, found nothing")
            continue
        rng = sends.get((row.index, row.sub))
        if rng is None and row.low is not None and row.high is not None:
            rng = (row.low, row.high)
        for text in _row_problems(row, var, rng):
            problems.append(f"{name}: {row.where} {row.name}: expected {text}")
    return problems


def missing_objects(od: ObjectDictionary, name: str) -> list[str]:
    """The required rows of the master's table that ``od`` lacks (a simulated drive cannot run without them)."""
    return [f"{name}: {row.where} {row.name}: expected in the object dictionary (the simulated drive needs it), "
            "found nothing" for row in ASSUMED if not row.optional and _variable(od, row.index, row.sub) is None]


def default_cycle_ms(profile: Profile) -> int | None:
    """The profile's loop period in whole ms (None when it has none: the run refuses that rate itself)."""
    period_ms = 1000.0 / profile.controllers.rate_hz.value
    return round(period_ms) if abs(period_ms - round(period_ms)) < 1e-9 else None


def interpolation_range_ms(od: ObjectDictionary | None) -> tuple[int, int]:
    """0x60C2:01 in ms the drive takes: its dictionary's limits when known, else the table's 1..100."""
    low, high = INTERPOLATION_PERIOD_MS
    var = _variable(od, o.INTERPOLATION_PERIOD, 1) if od is not None else None
    if var is not None:
        low = max(low, var.min if var.min is not None else low)
        high = var.max if var.max is not None else high
    return low, high


def bench_sends(profile: Profile, cycle_ms: int) -> dict[tuple[int, int], tuple[int, int]]:
    """The values this profile and loop period make the bench write (checked against the file's ranges)."""
    can_cfg = profile.can
    hb = round(can_cfg.drive_heartbeat_ms.value)
    action = can_cfg.drive.comm_loss_action.value
    return {
        (o.INTERPOLATION_PERIOD, 1): (cycle_ms, cycle_ms),
        (o.PRODUCER_HEARTBEAT, 0): (hb, hb),
        (o.ABORT_CONNECTION_OPTION, 0): (action, action),
    }


def check_od_file(path: Path, profile: Profile, cycle_ms: int | None = None) -> list[str]:
    """Load ``path`` and check it (ConfigError when it cannot be read); [] when the drive fits."""
    od = load_od_file(path)
    sends = bench_sends(profile, cycle_ms) if cycle_ms is not None else None
    return check_od(od, str(path), sends)


def require_od_file(profile: Profile, profile_path: str | Path | None, option: str | Path | None,
                    cycle_ms: int | None = None) -> Path | None:
    """Refuse (ConfigError, one line per mismatch) a drive dictionary the bench cannot work with."""
    path = od_file_for(profile, profile_path, option)
    if path is None:
        return None
    problems = check_od_file(path, profile, cycle_ms)
    if problems:
        raise ConfigError(problems)
    return path
