"""The object dictionary a simulated EPOS4 serves: built in code from the profile, or from an EDS/DCF.

Only the objects the bench (and a generic CiA 402 master) touches exist; everything else aborts with
"object does not exist", as a real drive would for an unknown index. The objects the master relies on
take their data type, access, PDO-mappability and limits from ``protocol/od_table.py`` (the table the
master checks a vendor's file against). ``od_from_file`` builds the dictionary from a vendor's file
instead (``crawlerbench plant --od FILE``), so the master meets a dictionary its constants did not write.
Identity is honest either way: the serial number reads "SIM" + node ID and 0x5FFF holds the marker
string, so a record can never claim hardware.
"""

from __future__ import annotations

import math

from canopen.objectdictionary import ObjectDictionary, ODRecord, ODVariable, import_od
from canopen.objectdictionary import datatypes as dt

from ..config import Profile
from ..protocol import cobid, pdo
from ..protocol import objects as eo
from ..protocol.od_table import ASSUMED

SIM_MARKER_TEXT = "crawlerbench-sim"
SIM_SERIAL_BASE = 0x53494D00  # ASCII "SIM\0" + node ID in the low byte
SIM_REVISION = 0x00010000  # guess: any revision is accepted by the profile
SUPPORTED_MODES_EPOS4 = 0x3A5  # PP, PV, HM, CSP, CSV, CST (maxon DCF)
DEFAULT_TPDO_TRANSMISSION = 1  # every SYNC
DEFAULT_RPDO_TRANSMISSION = 255  # asynchronous: applied on reception
MAPPING_ENTRIES = 8
DEFAULT_DECELERATION_RPM_S = 50000  # guess: 0x6084 / 0x6085 of an EPOS4 set for a short stop (read it on the drive)
SIM_MAX_MOTOR_SPEED_RPM = 10000  # guess: 0x6080 of an EC motor of this size (maxon's DCF default: 50000)


def sim_serial(node_id: int) -> int:
    """The serial number 0x1018:04 a simulated drive reports: "SIM" followed by its node ID."""
    return SIM_SERIAL_BASE | (node_id & 0xFF)


def current_limit_ma(profile: Profile) -> int:
    """0x3001:02 that lets the motor reach the profile's maximum wheel torque (derived, no margin)."""
    d = profile.drive
    gear = d.gear_internal.value * d.gear_shaft.value
    kt_nm_per_a = profile.can.drive.torque_constant_unm_per_a.value * 1e-6
    return math.ceil(d.torque_max_nm.value / gear / kt_nm_per_a * 1000.0)


def _var(
    name: str, index: int, sub: int, data_type: int, access: str, default: object, mappable: bool = False,
    relative: int | None = None,
) -> ODVariable:
    """``relative``: the default is this + node ID ($NODEID+... in an exported EDS)."""
    var = ODVariable(name, index, sub)
    var.data_type = data_type
    var.access_type = access
    var.default = default
    var.pdo_mappable = mappable
    if relative is not None:
        var.default_raw = f"$NODEID+0x{relative:X}"
        var.relative = True
    return var


def apply_assumptions(od: ObjectDictionary) -> None:
    """The master's table decides type, access, mappability and limits of every object it uses."""
    for row in ASSUMED:
        try:
            obj = od[row.index]
            var = obj if isinstance(obj, ODVariable) else obj[row.sub]
        except KeyError:
            continue
        var.data_type = row.data_type
        var.access_type = row.access
        var.pdo_mappable = var.pdo_mappable or row.mapped is not None
        if row.drive_range is not None:
            var.min, var.max = row.drive_range


def _record(name: str, index: int, members: list[ODVariable]) -> ODRecord:
    rec = ODRecord(name, index)
    for m in members:
        rec.add_member(m)
    return rec


def _pdo_mapping(index: int, entries: tuple[pdo.MappedObject, ...]) -> ODRecord:
    members = [_var("number_of_entries", index, 0, dt.UNSIGNED8, "rw", len(entries))]
    for sub in range(1, MAPPING_ENTRIES + 1):
        value = entries[sub - 1].mapping_entry if sub <= len(entries) else 0
        members.append(_var(f"mapping_entry_{sub}", index, sub, dt.UNSIGNED32, "rw", value))
    return _record(f"pdo_mapping_{index:04X}", index, members)


def default_mappings() -> tuple[dict[int, tuple[pdo.MappedObject, ...]], dict[int, tuple[pdo.MappedObject, ...]]]:
    """RPDO and TPDO mappings at power-on: the bench's plan, so a drive works even before it is mapped."""
    return {0: pdo.RPDO1}, {0: pdo.TPDO1, 1: pdo.TPDO2}


def build_object_dictionary(profile: Profile, node_id: int) -> ObjectDictionary:
    """The EPOS4 object dictionary for ``node_id`` with the profile's identity and scaling values."""
    od = ObjectDictionary()
    od.node_id = node_id
    _identity_objects(od, profile, node_id)
    _pdo_objects(od, node_id)
    _drive_objects(od, profile)
    apply_assumptions(od)
    return od


def _identity_objects(od: ObjectDictionary, profile: Profile, node_id: int) -> None:
    """0x1000-0x1018: device type, errors, heartbeats, identity (serial "SIM" + node ID)."""
    ident = profile.can.drive
    add = od.add_object
    add(_var("device_type", eo.DEVICE_TYPE, 0, dt.UNSIGNED32, "ro", int(ident.device_type.value)))
    add(_var("error_register", eo.ERROR_REGISTER, 0, dt.UNSIGNED8, "ro", 0, mappable=True))
    history = [_var("number_of_errors", eo.ERROR_HISTORY, 0, dt.UNSIGNED8, "rw", 0)]
    history += [_var(f"error_{i}", eo.ERROR_HISTORY, i, dt.UNSIGNED32, "ro", 0) for i in range(1, 9)]
    add(_record("error_history", eo.ERROR_HISTORY, history))
    add(_var("device_name", 0x1008, 0, dt.VISIBLE_STRING, "const", "EPOS4 (simulated)"))
    add(_record("consumer_heartbeat_time", eo.CONSUMER_HEARTBEAT, [
        _var("number_of_entries", eo.CONSUMER_HEARTBEAT, 0, dt.UNSIGNED8, "ro", 2),
        _var("consumer_1", eo.CONSUMER_HEARTBEAT, 1, dt.UNSIGNED32, "rw", 0),
        _var("consumer_2", eo.CONSUMER_HEARTBEAT, 2, dt.UNSIGNED32, "rw", 0),
    ]))
    add(_var("producer_heartbeat_time", eo.PRODUCER_HEARTBEAT, 0, dt.UNSIGNED16, "rw", 0))
    add(_record("error_behavior", eo.ERROR_BEHAVIOUR, [  # maxon's DCF: :01 = 0, pre-operational on a comm error
        _var("highest_sub_index", eo.ERROR_BEHAVIOUR, 0, dt.UNSIGNED8, "ro", 1),
        _var("communication_error", eo.ERROR_BEHAVIOUR, 1, dt.UNSIGNED8, "rw", 0),
    ]))
    revision = ident.revision.value if ident.revision.value is not None else SIM_REVISION
    add(_record("identity", eo.IDENTITY, [
        _var("number_of_entries", eo.IDENTITY, 0, dt.UNSIGNED8, "ro", 4),
        _var("vendor_id", eo.IDENTITY, 1, dt.UNSIGNED32, "ro", int(ident.vendor_id.value)),
        _var("product_code", eo.IDENTITY, 2, dt.UNSIGNED32, "ro", int(ident.product_code.value)),
        _var("revision_number", eo.IDENTITY, 3, dt.UNSIGNED32, "ro", int(revision)),
        _var("serial_number", eo.IDENTITY, 4, dt.UNSIGNED32, "ro", sim_serial(node_id), relative=SIM_SERIAL_BASE),
    ]))


def _pdo_objects(od: ObjectDictionary, node_id: int) -> None:
    """0x1400-0x1A03 with the bench's plan as the power-on mapping."""
    add = od.add_object
    rpdo_maps, tpdo_maps = default_mappings()
    for n in range(4):
        valid = 0 if n in rpdo_maps else 0x80000000
        add(_record(f"rpdo_{n + 1}_communication", eo.RPDO_COMM + n, [
            _var("highest_sub_index", eo.RPDO_COMM + n, 0, dt.UNSIGNED8, "ro", 2),
            _var("cob_id", eo.RPDO_COMM + n, 1, dt.UNSIGNED32, "rw", valid | (cobid.COB_RPDO[n] + node_id),
             relative=valid | cobid.COB_RPDO[n]),
            _var("transmission_type", eo.RPDO_COMM + n, 2, dt.UNSIGNED8, "rw", DEFAULT_RPDO_TRANSMISSION),
        ]))
        add(_pdo_mapping(eo.RPDO_MAP + n, rpdo_maps.get(n, ())))
    for n in range(4):
        valid = 0 if n in tpdo_maps else 0x80000000
        # EPOS4: sub-indices 0..3 only (no event timer 0x180x:05)
        add(_record(f"tpdo_{n + 1}_communication", eo.TPDO_COMM + n, [
            _var("highest_sub_index", eo.TPDO_COMM + n, 0, dt.UNSIGNED8, "ro", 3),
            _var("cob_id", eo.TPDO_COMM + n, 1, dt.UNSIGNED32, "rw", valid | (cobid.COB_TPDO[n] + node_id),
                 relative=valid | cobid.COB_TPDO[n]),
            _var("transmission_type", eo.TPDO_COMM + n, 2, dt.UNSIGNED8, "rw", DEFAULT_TPDO_TRANSMISSION),
            _var("inhibit_time", eo.TPDO_COMM + n, 3, dt.UNSIGNED16, "rw", 0),
        ]))
        add(_pdo_mapping(eo.TPDO_MAP + n, tpdo_maps.get(n, ())))


def _drive_objects(od: ObjectDictionary, profile: Profile) -> None:
    """maxon's 0x3000/0x3001, the simulator's marker, and the CiA 402 objects."""
    ident = profile.can.drive
    add = od.add_object
    add(_record("axis_configuration", eo.AXIS_CONFIG, [
        _var("highest_sub_index", eo.AXIS_CONFIG, 0, dt.UNSIGNED8, "ro", 5),
        _var("axis_configuration_miscellaneous", eo.AXIS_CONFIG, 4, dt.UNSIGNED32, "rw", 0),  # bit 0: polarity
        _var("main_sensor_resolution", eo.AXIS_CONFIG, 5, dt.UNSIGNED32, "ro",
             int(ident.encoder_increments_per_rev.value)),
    ]))
    add(_record("motor_data", eo.MOTOR_DATA, [
        _var("highest_sub_index", eo.MOTOR_DATA, 0, dt.UNSIGNED8, "ro", 5),
        _var("nominal_current", eo.MOTOR_DATA, 1, dt.UNSIGNED32, "rw", int(ident.nominal_current_ma.value)),
        _var("output_current_limit", eo.MOTOR_DATA, 2, dt.UNSIGNED32, "rw", current_limit_ma(profile)),
        _var("torque_constant", eo.MOTOR_DATA, 5, dt.UNSIGNED32, "rw", int(ident.torque_constant_unm_per_a.value)),
    ]))
    add(_var("sim_marker", eo.SIM_MARKER, 0, dt.VISIBLE_STRING, "const", SIM_MARKER_TEXT))
    add(_var("abort_connection_option_code", eo.ABORT_CONNECTION_OPTION, 0, dt.INTEGER16, "rw",
             int(ident.comm_loss_action.value)))
    add(_var("error_code", eo.ERROR_CODE, 0, dt.UNSIGNED16, "ro", 0, mappable=True))
    add(_var("controlword", eo.CONTROLWORD, 0, dt.UNSIGNED16, "rw", 0, mappable=True))
    add(_var("statusword", eo.STATUSWORD, 0, dt.UNSIGNED16, "ro", 0, mappable=True))
    add(_var("quick_stop_option_code", eo.QUICK_STOP_OPTION, 0, dt.INTEGER16, "rw", 6))
    for index, name in ((eo.PROFILE_DECELERATION, "profile_deceleration"),
                        (eo.QUICK_STOP_DECELERATION, "quick_stop_deceleration")):
        add(_var(name, index, 0, dt.UNSIGNED32, "rw", DEFAULT_DECELERATION_RPM_S))
    add(_var("modes_of_operation", eo.MODES_OF_OPERATION, 0, dt.INTEGER8, "rw", 0, mappable=True))
    add(_var("modes_of_operation_display", eo.MODES_DISPLAY, 0, dt.INTEGER8, "ro", 0, mappable=True))
    add(_var("position_actual_value", eo.POSITION_ACTUAL, 0, dt.INTEGER32, "ro", 0, mappable=True))
    add(_var("velocity_actual_value", eo.VELOCITY_ACTUAL, 0, dt.INTEGER32, "ro", 0, mappable=True))
    add(_var("target_torque", eo.TARGET_TORQUE, 0, dt.INTEGER16, "rw", 0, mappable=True))
    add(_var("motor_rated_torque", eo.MOTOR_RATED_TORQUE, 0, dt.UNSIGNED32, "ro",  # from 0x3001, as maxon's
             int(ident.nominal_current_ma.value) * int(ident.torque_constant_unm_per_a.value) // 1000))
    add(_var("torque_actual_value", eo.TORQUE_ACTUAL, 0, dt.INTEGER16, "ro", 0, mappable=True))
    add(_var("max_motor_speed", eo.MAX_MOTOR_SPEED, 0, dt.UNSIGNED32, "rw", SIM_MAX_MOTOR_SPEED_RPM))
    add(_var("si_unit_velocity", eo.SI_UNIT_VELOCITY, 0, dt.UNSIGNED32, "ro", int(ident.velocity_unit.value)))
    add(_var("torque_offset", 0x60B2, 0, dt.INTEGER16, "rw", 0, mappable=True))
    period_ms = round(1000.0 / profile.controllers.rate_hz.value)
    add(_record("interpolation_time_period", eo.INTERPOLATION_PERIOD, [
        _var("highest_sub_index", eo.INTERPOLATION_PERIOD, 0, dt.UNSIGNED8, "ro", 2),
        _var("interpolation_time_period_value", eo.INTERPOLATION_PERIOD, 1, dt.UNSIGNED8, "rw", period_ms),
        _var("interpolation_time_index", eo.INTERPOLATION_PERIOD, 2, dt.INTEGER8, "rw", -3),
    ]))
    add(_var("supported_drive_modes", eo.SUPPORTED_DRIVE_MODES, 0, dt.UNSIGNED32, "ro", SUPPORTED_MODES_EPOS4))
    add(_record("velocity_actual_value_averaged", 0x30D3, [
        _var("highest_sub_index", 0x30D3, 0, dt.UNSIGNED8, "ro", 1),
        _var("velocity_actual_value_averaged", 0x30D3, 1, dt.INTEGER32, "ro", 0, mappable=True),
    ]))


# Objects the simulation itself uses beyond the master's table: taken from the built-in dictionary when
# a vendor's file lacks them (the plant says which).
SIM_INTERNAL = ((eo.ERROR_REGISTER, 0), (eo.ERROR_CODE, 0), (eo.MOTOR_DATA, 2), (0x60B2, 0),
                (eo.QUICK_STOP_OPTION, 0), (eo.SIM_MARKER, 0))


def _variable(od: ObjectDictionary, index: int, sub: int) -> ODVariable | None:
    try:
        obj = od[index]
        return obj if isinstance(obj, ODVariable) else obj[sub]
    except KeyError:
        return None


def _complete(od: ObjectDictionary, builtin: ObjectDictionary) -> list[str]:
    """Add the SIM_INTERNAL objects the file lacks from ``builtin``; returns them as 0xIIII:SS."""
    added: list[str] = []
    for index, sub in SIM_INTERNAL:
        if _variable(od, index, sub) is not None:
            continue
        source = builtin[index]
        if isinstance(source, ODVariable):
            od.add_object(source)
        elif index in od:
            od[index].add_member(source[sub])
        else:
            od.add_object(_record(source.name, index, [source[0], source[sub]]))
        added.append(f"0x{index:04X}:{sub:02X}")
    return added


def od_from_file(path: str, profile: Profile, node_id: int) -> tuple[ObjectDictionary, list[str]]:
    """The dictionary of a vendor's EDS/DCF for ``node_id`` (a DCF's ParameterValue is the value served),
    completed with what the simulation needs (returned as a list), and with the simulator's honest identity."""
    od = import_od(path, node_id)
    od.node_id = node_id
    for obj in od.values():
        for var in [obj] if isinstance(obj, ODVariable) else obj.values():
            if getattr(var, "value", None) is not None:
                var.default = var.value
            if var.default is None:
                var.default = "" if var.data_type == dt.VISIBLE_STRING else 0
    added = _complete(od, build_object_dictionary(profile, node_id))
    serial = _variable(od, eo.IDENTITY, 4)
    if serial is not None:
        serial.default = sim_serial(node_id)
    return od, added
