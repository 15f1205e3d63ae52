"""Schema of a crawler profile: the machine, its drives, wheels, sensors, CAN set-up and controllers.

A profile describes one physical crawler. Setups (1wd / 2wd / 3wd) select which drivetrains carry a
motor and the torque limit that applies; everything else is shared.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from .common import NonNegativeFloat, PositiveFloat, Sourced, Strict

SetupName = Literal["1wd", "2wd", "3wd"]
SETUP_NAMES: tuple[str, ...] = ("1wd", "2wd", "3wd")
MOTOR_DATA_TOLERANCE_UNM = 1.0  # 0x6076 vs 0x3001:01 x 0x3001:05 / 1000: the drive rounds to whole µNm


class CrawlerBody(Strict):
    """The clamp as a rigid body rotating about the member axis (Eqs. 7-11)."""

    member_diameter_m: Sourced[PositiveFloat]
    rest_angle_rad: Sourced[float] = Field(description="zero-torque equilibrium angle (paper: -1.1 rad)")
    mass_kg: Sourced[PositiveFloat]
    inertia_kgm2: Sourced[PositiveFloat] = Field(description="J_c about the member axis")
    com_distance_m: Sourced[PositiveFloat] = Field(description="L1: member axis to centre of mass")
    wheel_radius_m: Sourced[PositiveFloat]
    wheel_inertia_kgm2: Sourced[PositiveFloat] = Field(description="J_w incl. reflected rotor+gear inertia")
    wheel_viscous_nms_per_rad: Sourced[NonNegativeFloat] = Field(description="b_i in Eq. 11")
    rolling_resistance_coeff: Sourced[NonNegativeFloat] = Field(description="mu_r in Eq. 9")
    viscous_friction_ns_per_rad: Sourced[NonNegativeFloat] = Field(description="mu_v in Eq. 9")
    rolling_smoothing_rad_s: Sourced[PositiveFloat] = Field(
        description="crawler rate over which rolling friction's sign is smoothed (tanh)"
    )
    slip_speed_floor_m_s: Sourced[PositiveFloat] = Field(
        description="speed floor of the slip denominators (Eq. 12) at standstill"
    )


class Clamp(Strict):
    """Static clamp geometry (Eqs. 2-6) and the paper's Table 2 correction."""

    drivetrain_angle_deg: Sourced[PositiveFloat] = Field(description="beta between drivetrains")
    piston_force_n: Sourced[PositiveFloat]
    l_1a_m: Sourced[PositiveFloat]
    l_la_m: Sourced[PositiveFloat]
    l_3b_m: Sourced[PositiveFloat]
    l_rb_m: Sourced[PositiveFloat]
    l_2c_m: Sourced[PositiveFloat]
    l_rc_m: Sourced[PositiveFloat]
    l_pc_m: Sourced[PositiveFloat]
    l_lc_m: Sourced[PositiveFloat]
    normal_force_reduction: Sourced[tuple[float, float, float]] = Field(
        description="fractional reduction of N1, N2, N3 (paper Table 2)"
    )


class Drive(Strict):
    """Motor + gearing shared by the three drivetrains (Eq. 1)."""

    gear_internal: Sourced[PositiveFloat]
    gear_shaft: Sourced[PositiveFloat]
    torque_continuous_nm: Sourced[PositiveFloat]
    torque_short_nm: Sourced[PositiveFloat]
    torque_max_nm: Sourced[PositiveFloat]


class Drivetrain(Strict):
    drivetrain: Literal[1, 2, 3]
    node_id: Sourced[int]


class MagicFormula(Strict):
    """Pacejka magic formula coefficients of one wheel (Eq. 13)."""

    b: float
    c: float
    d: float
    e: float
    source: str


class Sensors(Strict):
    imu_rate_hz: Sourced[PositiveFloat]
    imu_noise_var_rad2_s2: Sourced[NonNegativeFloat]
    encoder_rate_hz: Sourced[PositiveFloat]
    encoder_noise_var_rad2: Sourced[NonNegativeFloat]
    torque_rate_hz: Sourced[PositiveFloat]
    torque_noise_var_nm2: Sourced[NonNegativeFloat]


class Setup(Strict):
    driven: list[Literal[1, 2, 3]] = Field(min_length=1, max_length=3)
    torque_limit_nm: Sourced[PositiveFloat]
    open_loop_torque_nm: Sourced[float]
    description: str = ""

    @model_validator(mode="after")
    def _unique(self) -> Setup:
        if len(set(self.driven)) != len(self.driven):
            raise ValueError("each drivetrain at most once in 'driven'")
        return self


class PidParams(Strict):
    kp: Sourced[float]
    ki: Sourced[float]
    kd: Sourced[float]
    n: Sourced[PositiveFloat]


class SlipParams(Strict):
    k: Sourced[PositiveFloat]
    a: Sourced[PositiveFloat]
    rho_r: Sourced[NonNegativeFloat]
    desired_slip: Sourced[PositiveFloat]
    observer_time_constant_s: Sourced[PositiveFloat]
    supervisor_on: Sourced[PositiveFloat]
    supervisor_off: Sourced[PositiveFloat]
    switching: Literal["sign", "boundary"] = "sign"
    boundary_layer: Sourced[PositiveFloat]
    transfer_time_constant_s: Sourced[PositiveFloat] = Field(
        default_factory=lambda: Sourced[float](
            value=0.04,
            source="estimate: bumpless hand-over PID <-> slip law, two 50 Hz samples (paper silent)",
        ),
        description="decay of the torque offset kept at a supervisor hand-over (no torque jump)",
    )
    rate_filter_time_s: Sourced[NonNegativeFloat] = Field(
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
            raise ValueError("supervisor_off below supervisor_on (hysteresis)")
        return self


class Controllers(Strict):
    rate_hz: Sourced[PositiveFloat]
    pid: PidParams
    slip: SlipParams


class DriveIdentity(Strict):
    """What each EPOS4 must report over SDO before it may be enabled."""

    device_type: Sourced[int]
    vendor_id: Sourced[int]
    product_code: Sourced[int]
    revision: Sourced[int | None]
    motor_rated_torque_unm: Sourced[PositiveFloat] = Field(description="0x6076")
    nominal_current_ma: Sourced[PositiveFloat] = Field(description="0x3001:01")
    torque_constant_unm_per_a: Sourced[PositiveFloat] = Field(description="0x3001:05")
    encoder_increments_per_rev: Sourced[PositiveFloat] = Field(description="0x3000:05")
    velocity_unit: Sourced[int] = Field(description="0x60A9 (rpm = 0x00B44700)")
    comm_loss_action: Sourced[int] = Field(description="0x6007")
    od_file: str | None = Field(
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


class ImuFraming(Strict):
    """How the IMU's crawler rate arrives on the bus (the real framing is unknown: see README)."""

    kind: Literal["canopen-tpdo", "raw", "easyprofile"]
    can_id: int = Field(ge=0, le=0x7FF)
    byte_offset: int = Field(default=0, ge=0, le=7)
    dtype: Literal["int16", "int32", "float32"] = "int16"
    scale: float = 1.0e-4
    unit: Literal["rad_s", "deg_s"] = "rad_s"
    axis: Literal[0, 1, 2] = 2
    sign: Literal[-1, 1] = 1
    bias_rad_s: float = 0.0
    source: str = ""


class Can(Strict):
    interface: str = "socketcan"
    channel: str = "can0"
    bitrate: Sourced[int]
    master_node_id: Sourced[int]
    master_heartbeat_ms: Sourced[PositiveFloat]
    drive_heartbeat_ms: Sourced[PositiveFloat]
    drive_consumer_timeout_ms: Sourced[PositiveFloat]
    master_consumer_timeout_ms: Sourced[PositiveFloat]
    sdo_timeout_s: Sourced[PositiveFloat]
    stale_cycles: Sourced[int]
    transition_timeout_s: Sourced[PositiveFloat] = Field(
        default_factory=lambda: Sourced[float](
            value=0.5, source="estimate: one CiA 402 state change takes a few cycles; 0.5 s is generous"
        ),
        description="timeout of each CiA 402 transition during bring-up and stop",
    )
    bring_up_timeout_s: Sourced[PositiveFloat] = Field(
        default_factory=lambda: Sourced[float](
            value=5.0, source="estimate: from NMT start to torque streaming on all drives"
        ),
        description="overall limit from NMT start to torque streaming",
    )
    drive: DriveIdentity
    imu_node_id: Sourced[int]
    imu_stale_s: Sourced[PositiveFloat]
    imu: ImuFraming


class Profile(Strict):
    schema_version: Literal[1]
    name: str
    description: str = ""
    crawler: CrawlerBody
    clamp: Clamp
    drive: Drive
    drivetrains: list[Drivetrain] = Field(min_length=3, max_length=3)
    wheels: list[MagicFormula] = Field(min_length=3, max_length=3)
    sensors: Sensors
    setups: dict[SetupName, Setup]
    controllers: Controllers
    can: Can

    @model_validator(mode="after")
    def _drivetrains(self) -> Profile:
        if sorted(d.drivetrain for d in self.drivetrains) != [1, 2, 3]:
            raise ValueError("drivetrains 1, 2 and 3 each exactly once")
        ids = [d.node_id.value for d in self.drivetrains] + [self.can.imu_node_id.value]
        if len(set(ids)) != len(ids) or not all(1 <= i <= 127 for i in ids):
            raise ValueError("distinct CANopen node IDs in 1..127 for drives and IMU")
        return self

    def node_id(self, drivetrain: int) -> int:
        return next(d.node_id.value for d in self.drivetrains if d.drivetrain == drivetrain)

    def setup(self, name: str) -> Setup:
        return self.setups[name]  # type: ignore[index]
