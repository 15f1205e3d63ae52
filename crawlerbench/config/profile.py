"""Schema of a crawler profile: the machine, its drives, wheels, sensors, CAN set-up and controllers.

A profile describes one physical crawler. Setups (1wd / 2wd / 3wd) select which drivetrains carry a
motor and the torque limit that applies; everything else is shared.

Every number has a physical or protocol range, and the rules that span fields live here as model
validators (``Profile._cross_checks``), so ``crawlerbench check`` refuses exactly what ``run`` would:
node IDs distinct, the IMU's COB-ID free of every other node's, heartbeat times that fit their
objects and a drive consumer timeout that outlasts the master's heartbeat with margin, a
communication-loss action that stops the drive, torque limits within what the drive can give, and a
loop period that 0x60C2:01 can hold. docs/validation.md says why each rule is what it is.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, Field, model_validator

from .common import (
    U32,
    Fraction,
    Int,
    Name,
    NodeId,
    NotBool,
    Real,
    Source,
    Sourced,
    Strict,
    Text,
    between,
    raise_problems,
)
from .protocol_rules import can_problems, torque_problems

SetupName = Literal["1wd", "2wd", "3wd"]
SETUP_NAMES: tuple[str, ...] = ("1wd", "2wd", "3wd")
MOTOR_DATA_TOLERANCE_UNM = 1.0  # 0x6076 vs 0x3001:01 x 0x3001:05 / 1000: the drive rounds to whole µNm

Length = between(0.0, 10.0, "m", lo_open=True)


class CrawlerBody(Strict):
    """The clamp as a rigid body rotating about the member axis (Eqs. 7-11)."""

    member_diameter_m: Sourced[between(0.0, 10.0, "m", lo_open=True)]
    rest_angle_rad: Sourced[between(-3.1416, 3.1416, "rad")] = Field(
        description="zero-torque equilibrium angle (paper: -1.1 rad)")
    mass_kg: Sourced[between(0.0, 5000.0, "kg", lo_open=True)]
    inertia_kgm2: Sourced[between(0.0, 10000.0, "kg m2", lo_open=True)] = Field(
        description="J_c about the member axis")
    com_distance_m: Sourced[Length] = Field(description="L1: member axis to centre of mass")
    wheel_radius_m: Sourced[between(0.0, 1.0, "m", lo_open=True)]
    wheel_inertia_kgm2: Sourced[between(0.0, 1000.0, "kg m2", lo_open=True)] = Field(
        description="J_w incl. reflected rotor+gear inertia")
    wheel_viscous_nms_per_rad: Sourced[between(0.0, 10000.0, "N m s/rad")] = Field(description="b_i in Eq. 11")
    rolling_resistance_coeff: Sourced[Fraction] = Field(description="mu_r in Eq. 9")
    viscous_friction_ns_per_rad: Sourced[between(0.0, 1e6, "N s/rad")] = Field(description="mu_v in Eq. 9")
    rolling_smoothing_rad_s: Sourced[between(0.0, 10.0, "rad/s", lo_open=True)] = Field(
        description="crawler rate over which rolling friction's sign is smoothed (tanh)"
    )
    slip_speed_floor_m_s: Sourced[between(0.0, 1.0, "m/s", lo_open=True)] = Field(
        description="speed floor of the slip denominators (Eq. 12) at standstill"
    )


class Clamp(Strict):
    """Static clamp geometry (Eqs. 2-6) and the paper's Table 2 correction."""

    drivetrain_angle_deg: Sourced[between(0.0, 180.0, "deg", lo_open=True, hi_open=True)] = Field(
        description="beta between drivetrains")
    piston_force_n: Sourced[between(0.0, 1e6, "N", lo_open=True)]
    l_1a_m: Sourced[Length]
    l_la_m: Sourced[Length]
    l_3b_m: Sourced[Length]
    l_rb_m: Sourced[Length]
    l_2c_m: Sourced[Length]
    l_rc_m: Sourced[Length]
    l_pc_m: Sourced[Length]
    l_lc_m: Sourced[Length]
    normal_force_reduction: Sourced[tuple[Fraction, Fraction, Fraction]] = Field(
        description="fractional reduction of N1, N2, N3 (paper Table 2), each in [0, 1]"
    )


WheelTorque = between(0.0, 10000.0, "Nm", lo_open=True)


class Drive(Strict):
    """Motor + gearing shared by the three drivetrains (Eq. 1)."""

    gear_internal: Sourced[between(0.0, 10000.0, lo_open=True)]
    gear_shaft: Sourced[between(0.0, 100.0, lo_open=True)]
    torque_continuous_nm: Sourced[WheelTorque]
    torque_short_nm: Sourced[WheelTorque]
    torque_max_nm: Sourced[WheelTorque]

    @model_validator(mode="after")
    def _ordered(self) -> Drive:
        items = []
        if self.torque_short_nm.value < self.torque_continuous_nm.value:
            items.append(("torque_short_nm.value", f"at least torque_continuous_nm "
                          f"({self.torque_continuous_nm.value:g} Nm)", self.torque_short_nm.value))
        if self.torque_max_nm.value < self.torque_short_nm.value:
            items.append(("torque_max_nm.value", f"at least torque_short_nm ({self.torque_short_nm.value:g} Nm)",
                          self.torque_max_nm.value))
        raise_problems(items)
        return self


class Drivetrain(Strict):
    drivetrain: Annotated[Literal[1, 2, 3], NotBool]
    node_id: Sourced[NodeId]
    direction: Sourced[Literal[-1, 1]] = Field(
        default_factory=lambda: Sourced[Literal[-1, 1]](
            value=1, source="guess: not measured yet; `crawlerbench jog` measures it"),
        description="+1: the drive's positive torque turns this wheel the crawler's positive way; -1 mirrored",
    )
    polarity: Sourced[Literal[0, 1]] = Field(
        default_factory=lambda: Sourced[Literal[0, 1]](
            value=0, source="datasheet: EPOS4 default 0x3000:04 bit 0 = 0 (polarity normal)"),
        description="0x3000:04 bit 0 the drive must report: the setting ``direction`` holds for",
    )


class MagicFormula(Strict):
    """Pacejka magic formula coefficients of one wheel (Eq. 13): mu = D sin(C atan(B s - E (B s - atan(B s))))."""

    b: between(0.0, 1e5, lo_open=True)
    c: between(0.0, 10.0, lo_open=True)
    d: between(0.0, 10.0, lo_open=True)
    e: between(-10.0, 10.0)
    source: Source


SensorRate = between(0.0, 10000.0, "Hz", lo_open=True)


class Sensors(Strict):
    imu_rate_hz: Sourced[SensorRate]
    imu_noise_var_rad2_s2: Sourced[between(0.0, 1.0, "rad2/s2")]
    encoder_rate_hz: Sourced[SensorRate]
    encoder_noise_var_rad2: Sourced[between(0.0, 1.0, "rad2")]
    torque_rate_hz: Sourced[SensorRate]
    torque_noise_var_nm2: Sourced[between(0.0, 100.0, "Nm2")]


class Setup(Strict):
    driven: list[Annotated[Literal[1, 2, 3], NotBool]] = Field(min_length=1, max_length=3)
    torque_limit_nm: Sourced[WheelTorque]
    open_loop_torque_nm: Sourced[between(-10000.0, 10000.0, "Nm")]
    description: Text = ""

    @model_validator(mode="after")
    def _unique(self) -> Setup:
        items = []
        if len(set(self.driven)) != len(self.driven):
            items.append(("driven", "each drivetrain at most once", self.driven))
        limit = self.torque_limit_nm.value
        if abs(self.open_loop_torque_nm.value) > limit:
            items.append(("open_loop_torque_nm.value", f"a torque within the setup's limit of ±{limit:g} Nm",
                          self.open_loop_torque_nm.value))
        raise_problems(items)
        return self


Gain = between(-1e6, 1e6)


class PidParams(Strict):
    kp: Sourced[between(0.0, 1e6)]  # a negative P or I gain is positive feedback: the loop runs away
    ki: Sourced[between(0.0, 1e6)]
    kd: Sourced[Gain]  # the paper's Table 4 derivative gain is negative
    n: Sourced[between(0.0, 1e5, "rad/s", lo_open=True)]


SlipShare = between(0.0, 1.0, lo_open=True)
TimeConstant = between(0.0, 10.0, "s", lo_open=True)


class SlipParams(Strict):
    k: Sourced[between(0.0, 1e4, "1/s", lo_open=True)]
    a: Sourced[between(0.0, 1e4, lo_open=True)]
    rho_r: Sourced[between(0.0, 1e4, "Nm")]
    desired_slip: Sourced[SlipShare]
    observer_time_constant_s: Sourced[TimeConstant]
    supervisor_on: Sourced[SlipShare]
    supervisor_off: Sourced[SlipShare]
    switching: Literal["sign", "boundary"] = "sign"
    boundary_layer: Sourced[SlipShare]
    transfer_time_constant_s: Sourced[TimeConstant] = Field(
        default_factory=lambda: Sourced[float](
            value=0.04,
            source="estimate: bumpless hand-over PID <-> slip law, two 50 Hz samples (paper silent)",
        ),
        description="decay of the torque offset kept at a supervisor hand-over (no torque jump)",
    )
    rate_filter_time_s: Sourced[between(0.0, 10.0, "s")] = Field(
        default_factory=lambda: Sourced[float](
            value=0.05,
            source="estimate: complementary filter of IMU rate vs slowest wheel for the slip estimate; "
                   "0.05 s removes the Table 1 gyro noise and the 43 Hz sample-and-hold lag (paper silent)",
        ),
        description="time constant of the crawler-rate filter behind the slip estimate; 0 uses the raw IMU rate",
    )

    @model_validator(mode="after")
    def _hysteresis(self) -> SlipParams:
        if not self.supervisor_off.value < self.supervisor_on.value:
            raise_problems([("supervisor_off.value", f"below supervisor_on ({self.supervisor_on.value:g}, "
                             "hysteresis)", self.supervisor_off.value)])
        return self


def _whole_ms_period(rate_hz: float) -> float:
    """0x60C2:01 (U8 ms, maxon's range 0..100) holds the loop period: a whole ms in 1..100."""
    period_ms = 1000.0 / rate_hz
    if not (1 <= round(period_ms) <= 100 and abs(period_ms - round(period_ms)) < 1e-9):
        raise ValueError("a loop rate in Hz whose period is a whole number of ms in 1..100 (0x60C2:01), "
                         "e.g. 10, 20, 50, 100, 200, 250, 500, 1000")
    return rate_hz


LoopRate = Annotated[between(10.0, 1000.0, "Hz"), AfterValidator(_whole_ms_period)]


class Controllers(Strict):
    rate_hz: Sourced[LoopRate]
    pid: PidParams
    slip: SlipParams


PositiveU32 = between(1, 0xFFFF_FFFF, integer=True)


class DriveIdentity(Strict):
    """What each EPOS4 must report over SDO before it may be enabled."""

    device_type: Sourced[U32]
    vendor_id: Sourced[U32]
    product_code: Sourced[U32]
    revision: Sourced[U32 | None]
    motor_rated_torque_unm: Sourced[between(0.0, 0xFFFF_FFFF, "µNm", lo_open=True)] = Field(
        description="0x6076 (U32)")
    nominal_current_ma: Sourced[between(0.0, 0xFFFF_FFFF, "mA", lo_open=True)] = Field(
        description="0x3001:01 (U32)")
    torque_constant_unm_per_a: Sourced[between(0.0, 0xFFFF_FFFF, "µNm/A", lo_open=True)] = Field(
        description="0x3001:05 (U32)")
    encoder_increments_per_rev: Sourced[between(0.0, 0xFFFF_FFFF, "increments", lo_open=True)] = Field(
        description="0x3000:05 (U32)")
    velocity_unit: Sourced[U32] = Field(description="0x60A9 (rpm = 0x00B44700)")
    comm_loss_action: Sourced[Int] = Field(
        description="0x6007 abort connection option: 1 fault, 2 disable voltage, 3 quick stop (0 = none: refused)")
    od_file: Annotated[str, Field(min_length=1, max_length=4096)] | None = Field(
        default=None, description="the drives' EDS/DCF (relative to the profile, or absolute): checked before enabling"
    )

    @model_validator(mode="after")
    def _motor_data(self) -> DriveIdentity:
        """maxon drives hold 0x6076 = 0x3001:01 x 0x3001:05 / 1000 (µNm = mA x µNm/A / 1000): a triple
        that breaks it cannot come from one drive. Tolerance: the drive's integer rounding (< 1 µNm)."""
        product = self.nominal_current_ma.value * self.torque_constant_unm_per_a.value / 1000.0
        if abs(self.motor_rated_torque_unm.value - product) >= MOTOR_DATA_TOLERANCE_UNM:
            raise ValueError(
                f"motor_rated_torque_unm = nominal_current_ma x torque_constant_unm_per_a / 1000 "
                f"(0x6076 = 0x3001:01 x 0x3001:05 / 1000 on maxon drives) = {product:g} (within "
                f"{MOTOR_DATA_TOLERANCE_UNM:g}), found {self.motor_rated_torque_unm.value:g}"
            )
        return self


IMU_VALUE_BYTES = {"int16": 2, "int32": 4, "float32": 4}


class ImuFraming(Strict):
    """How the IMU's crawler rate arrives on the bus (the real framing is unknown: see README)."""

    kind: Literal["canopen-tpdo", "raw", "easyprofile"]
    can_id: Int = Field(description="11-bit COB-ID; checked against every other node's IDs by the profile")
    byte_offset: between(0, 7, integer=True) = 0
    dtype: Literal["int16", "int32", "float32"] = "int16"
    byte_order: Literal["little", "big"] = "little"
    scale: between(-1e6, 1e6) = 1.0e-4
    unit: Literal["rad_s", "deg_s"] = "rad_s"
    axis: Annotated[Literal[0, 1, 2], NotBool] = 2
    sign: Annotated[Literal[-1, 1], NotBool] = 1
    bias_rad_s: between(-100.0, 100.0, "rad/s") = 0.0
    source: Text = ""

    @model_validator(mode="after")
    def _fits(self) -> ImuFraming:
        items = []
        size = IMU_VALUE_BYTES[self.dtype]
        if self.kind != "easyprofile" and self.byte_offset + size > 8:
            items.append(("byte_offset", f"an offset <= {8 - size} so the {self.dtype} fits the 8-byte frame",
                          self.byte_offset))
        if self.scale == 0:
            items.append(("scale", "a non-zero scale", self.scale))
        raise_problems(items)
        return self


def _whole_ms(v: float) -> float:
    if v != round(v):
        raise ValueError("a whole number of ms (the heartbeat objects 0x1016/0x1017 hold U16 ms)")
    return v


HeartbeatMs = Annotated[between(1, 0xFFFF, "ms"), AfterValidator(_whole_ms)]
BITRATES = (1_000_000, 800_000, 500_000, 250_000, 125_000, 50_000, 20_000, 10_000)  # CiA 301 bit timing table


def _bitrate(v: int) -> int:
    if v not in BITRATES:
        raise ValueError(f"a CANopen bit rate in bit/s, one of {', '.join(str(b) for b in BITRATES)}")
    return v


class Can(Strict):
    interface: Annotated[str, Field(min_length=1, max_length=100)] = "socketcan"
    channel: Annotated[str, Field(min_length=1, max_length=100)] = "can0"
    bitrate: Sourced[Annotated[Int, AfterValidator(_bitrate)]]
    master_node_id: Sourced[NodeId]
    master_heartbeat_ms: Sourced[HeartbeatMs]
    drive_heartbeat_ms: Sourced[HeartbeatMs]
    drive_consumer_timeout_ms: Sourced[HeartbeatMs]
    master_consumer_timeout_ms: Sourced[HeartbeatMs]
    sdo_timeout_s: Sourced[between(0.0, 10.0, "s", lo_open=True)]
    stale_cycles: Sourced[between(1, 100, "cycles", integer=True)]
    transition_timeout_s: Sourced[between(0.0, 10.0, "s", lo_open=True)] = Field(
        default_factory=lambda: Sourced[float](
            value=0.5, source="estimate: one CiA 402 state change takes a few cycles; 0.5 s is generous"
        ),
        description="timeout of each CiA 402 transition during bring-up and stop",
    )
    bring_up_timeout_s: Sourced[between(0.0, 60.0, "s", lo_open=True)] = Field(
        default_factory=lambda: Sourced[float](
            value=5.0, source="estimate: from NMT start to torque streaming on all drives"
        ),
        description="overall limit from NMT start to torque streaming",
    )
    quick_stop_timeout_s: Sourced[between(0.0, 30.0, "s", lo_open=True)] = Field(
        default_factory=lambda: Sourced[float](
            value=2.0, source="estimate: 8000 rpm on the EPOS4's 10000 rpm/s quick-stop deceleration (0x6085) "
                              "takes 0.8 s; 2 s is generous"),
        description="longest wait for a drive's own quick-stop ramp before disable voltage",
    )
    standstill_rpm: Sourced[between(0.0, 1000.0, "rpm", lo_open=True)] = Field(
        default_factory=lambda: Sourced[float](
            value=30.0, source="estimate: 30 motor rpm = 0.006 rad/s at the wheel through 494:1, well below any "
                               "trial speed"),
        description="motor speed (0x606C) below which a quick-stopped drive counts as stopped",
    )
    drive: DriveIdentity
    imu_node_id: Sourced[NodeId]
    imu_stale_s: Sourced[between(0.0, 2.0, "s", lo_open=True)]
    imu: ImuFraming


class Profile(Strict):
    schema_version: Annotated[Literal[1], NotBool]
    name: Name
    description: Text = ""
    crawler: CrawlerBody
    clamp: Clamp
    drive: Drive
    drivetrains: list[Drivetrain] = Field(min_length=3, max_length=3)
    wheels: list[MagicFormula] = Field(min_length=3, max_length=3)
    sensors: Sensors
    setups: dict[SetupName, Setup] = Field(min_length=1)
    controllers: Controllers
    can: Can

    @model_validator(mode="after")
    def _cross_checks(self) -> Profile:
        if sorted(d.drivetrain for d in self.drivetrains) != [1, 2, 3]:
            raise_problems([("drivetrains", "drivetrains 1, 2 and 3 each exactly once",
                             [d.drivetrain for d in self.drivetrains])])
        raise_problems(can_problems(self) + torque_problems(self))
        return self

    def node_id(self, drivetrain: int) -> int:
        return next(d.node_id.value for d in self.drivetrains if d.drivetrain == drivetrain)

    def drivetrain_of(self, node_id: int) -> Drivetrain:
        """The drivetrain entry whose drive has ``node_id``."""
        return next(d for d in self.drivetrains if d.node_id.value == node_id)

    def setup(self, name: str) -> Setup:
        return self.setups[name]  # type: ignore[index]


__all__ = ["SETUP_NAMES", "Profile", "Real", "Setup"]
