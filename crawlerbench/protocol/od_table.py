"""What the master assumes about each EPOS4 object it reads, writes or maps: one table.

Both sides use it: the check of a vendor's EDS/DCF before any drive is enabled
(``devices/od_check.py``) and the simulated drive's dictionary (``sim/epos4_od.py``), which takes
each of these objects' data type, access, PDO-mappability and range from here. A drive whose file
disagrees with a row is refused with one line naming the row.

``access`` is the access type the simulated drive declares (maxon's DCF: ro / rw / rww / rwr / const);
the check asks only for what the master does with it: ``read`` needs a readable object, ``write`` a
writable one. ``mapped`` ("rpdo" / "tpdo") needs PDO-mappable. ``low``/``high`` bound the values the
master writes or sends (for a PDO-mapped object: the values it streams); a file whose range is narrower
refuses the drive. ``optional``: shown by ``commission`` where present, never required. ``drive_range``:
the limits the simulated drive declares and enforces (from maxon's DCF of an EPOS4 50/15).
"""

from __future__ import annotations

from dataclasses import dataclass

from canopen.objectdictionary import datatypes as dt

from . import objects as o

DATA_TYPE_NAMES = {
    dt.BOOLEAN: "BOOLEAN", dt.INTEGER8: "INTEGER8", dt.INTEGER16: "INTEGER16", dt.INTEGER32: "INTEGER32",
    dt.UNSIGNED8: "UNSIGNED8", dt.UNSIGNED16: "UNSIGNED16", dt.UNSIGNED32: "UNSIGNED32",
    dt.VISIBLE_STRING: "VISIBLE_STRING", dt.INTEGER64: "INTEGER64", dt.UNSIGNED64: "UNSIGNED64",
    dt.REAL32: "REAL32",
}
READABLE = frozenset({"ro", "rw", "rwr", "rww", "const"})
WRITABLE = frozenset({"rw", "wo", "rwr", "rww"})
INTERPOLATION_PERIOD_MS = (1, 100)  # 0x60C2:01, U8 0..100 on maxon's DCF; 0 is no period at all


@dataclass(frozen=True)
class Assumed:
    index: int
    sub: int
    name: str
    data_type: int
    access: str
    read: bool = False
    write: bool = False
    mapped: str | None = None  # "rpdo" | "tpdo"
    low: int | None = None
    high: int | None = None
    optional: bool = False
    drive_range: tuple[int, int] | None = None  # the simulated drive's LowLimit..HighLimit (maxon's DCF)

    @property
    def where(self) -> str:
        return f"0x{self.index:04X}:{self.sub:02X}"


def _pdo_rows() -> list[Assumed]:
    """Communication and mapping records of all four RPDOs and TPDOs: the bench disables, maps, enables."""
    rows: list[Assumed] = []
    for kind, comm, mapping in (("RPDO", o.RPDO_COMM, o.RPDO_MAP), ("TPDO", o.TPDO_COMM, o.TPDO_MAP)):
        for n in range(4):
            rows.append(Assumed(comm + n, 1, f"{kind}{n + 1} COB-ID", dt.UNSIGNED32, "rw", write=True))
            if (kind, n) in (("RPDO", 0), ("TPDO", 0), ("TPDO", 1)):
                rows.append(Assumed(comm + n, 2, f"{kind}{n + 1} transmission type", dt.UNSIGNED8, "rw",
                                    write=True, low=1, high=1))
                rows.append(Assumed(mapping + n, 0, f"{kind}{n + 1} mapping count", dt.UNSIGNED8, "rw",
                                    write=True, low=0, high=3))
                rows += [Assumed(mapping + n, s, f"{kind}{n + 1} mapping entry {s}", dt.UNSIGNED32, "rw", write=True)
                         for s in (1, 2, 3)]
    return rows


ASSUMED: tuple[Assumed, ...] = (
    Assumed(o.DEVICE_TYPE, 0, "device type", dt.UNSIGNED32, "ro", read=True),
    Assumed(o.CONSUMER_HEARTBEAT, 1, "consumer heartbeat time 1", dt.UNSIGNED32, "rw", write=True),
    Assumed(o.PRODUCER_HEARTBEAT, 0, "producer heartbeat time", dt.UNSIGNED16, "rw", write=True),
    Assumed(o.IDENTITY, 1, "vendor ID", dt.UNSIGNED32, "ro", read=True),
    Assumed(o.IDENTITY, 2, "product code", dt.UNSIGNED32, "ro", read=True),
    Assumed(o.IDENTITY, 3, "revision number", dt.UNSIGNED32, "ro", read=True),
    Assumed(o.IDENTITY, 4, "serial number", dt.UNSIGNED32, "ro", read=True, optional=True),
    *_pdo_rows(),
    Assumed(o.AXIS_CONFIG, o.AXIS_CONFIG_MISC, "axis configuration miscellaneous", dt.UNSIGNED32, "rw", read=True,
            optional=True),
    Assumed(o.AXIS_CONFIG, o.AXIS_CONFIG_RESOLUTION, "main sensor resolution", dt.UNSIGNED32, "ro", read=True),
    Assumed(o.MOTOR_DATA, 1, "nominal current", dt.UNSIGNED32, "rw", read=True),
    Assumed(o.MOTOR_DATA, 2, "output current limit", dt.UNSIGNED32, "rw", read=True, optional=True),
    Assumed(o.MOTOR_DATA, 5, "torque constant", dt.UNSIGNED32, "rw", read=True),
    Assumed(o.ABORT_CONNECTION_OPTION, 0, "abort connection option code", dt.INTEGER16, "rw", read=True, write=True),
    Assumed(o.CONTROLWORD, 0, "controlword", dt.UNSIGNED16, "rw", write=True, mapped="rpdo"),
    Assumed(o.STATUSWORD, 0, "statusword", dt.UNSIGNED16, "ro", read=True, mapped="tpdo"),
    Assumed(o.QUICK_STOP_OPTION, 0, "quick stop option code", dt.INTEGER16, "rw", read=True, optional=True),
    Assumed(o.MODES_OF_OPERATION, 0, "modes of operation", dt.INTEGER8, "rw", write=True, mapped="rpdo",
            low=o.MODE_CST, high=o.MODE_CST),
    Assumed(o.MODES_DISPLAY, 0, "modes of operation display", dt.INTEGER8, "ro", read=True, mapped="tpdo"),
    Assumed(o.POSITION_ACTUAL, 0, "position actual value", dt.INTEGER32, "ro", read=True, mapped="tpdo"),
    Assumed(o.VELOCITY_ACTUAL, 0, "velocity actual value", dt.INTEGER32, "ro", read=True, mapped="tpdo"),
    Assumed(o.TARGET_TORQUE, 0, "target torque", dt.INTEGER16, "rw", write=True, mapped="rpdo",
            low=-o.TORQUE_LIMIT_PERMILLE, high=o.TORQUE_LIMIT_PERMILLE,
            drive_range=(-o.TORQUE_LIMIT_PERMILLE, o.TORQUE_LIMIT_PERMILLE)),
    Assumed(o.MOTOR_RATED_TORQUE, 0, "motor rated torque", dt.UNSIGNED32, "ro", read=True),
    Assumed(o.TORQUE_ACTUAL, 0, "torque actual value", dt.INTEGER16, "ro", read=True, mapped="tpdo"),
    Assumed(o.MAX_MOTOR_SPEED, 0, "max motor speed", dt.UNSIGNED32, "rw", read=True, optional=True),
    Assumed(o.SI_UNIT_VELOCITY, 0, "SI unit velocity", dt.UNSIGNED32, "ro", read=True),
    Assumed(o.INTERPOLATION_PERIOD, 1, "interpolation time period value", dt.UNSIGNED8, "rw", write=True,
            low=INTERPOLATION_PERIOD_MS[0], high=INTERPOLATION_PERIOD_MS[1], drive_range=(0, 100)),
)
ASSUMED_BY_KEY: dict[tuple[int, int], Assumed] = {(a.index, a.sub): a for a in ASSUMED}
