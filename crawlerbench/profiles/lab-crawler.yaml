# The lab crawler of Uth et al. (2025), "Slip Prevention for Offshore External Crawler Robots".
# Every parameter says where it comes from: "paper: <table/equation/section>", "datasheet: ...",
# "estimate: <why>" where the paper leaves it out, or "calibrated: ..." where `crawlerbench calibrate
# --targets paper` fitted an estimate within its stated bounds to the paper's facts (targets/paper.yaml;
# docs/results.md says which facts hold and why the others cannot).
schema_version: 1
name: lab-crawler
description: One clamp of the SubC Partners pipe crawler on a 1.08 m member, three EPOS4-driven drivetrains.

crawler:
  member_diameter_m: {value: 1.08, source: "paper: Section 2 (test member)"}
  rest_angle_rad: {value: -1.1, source: "paper: Section 5.3 (equilibrium position, start of every test)"}
  mass_kg: {value: 120.0, bounds: [80.0, 250.0], source: "estimate: aluminium clamp frame, two arms, hydraulic piston and three drivetrains with motors; calibrated with com_distance_m so gravity at 1 rad from rest still leaves the 3wd PID torque headroom (docs/model.md)"}
  inertia_kgm2: {value: 60.0, bounds: [20.0, 150.0], source: "estimate: 120 kg at a radius of gyration of about 0.7 m about the member axis"}
  com_distance_m: {value: 0.221365, bounds: [0.05, 0.40], source: "calibrated: paper.yaml on 2026-12-15; L1*m*g = 260 Nm: the load grows as the crawler climbs, so 2wd stalls after 13 s on NOM (Section 8.1) while 3wd keeps driving (docs/results.md)"}
  wheel_radius_m: {value: 0.03, bounds: [0.030, 0.045], source: "calibrated: paper.yaml on 2026-12-15; 60 mm nylon wheels, at the lower bound: 3 x 54 Nm then carries 5.4 kN, so 3wd stays traction- and not torque-limited under the raised rolling resistance while 2wd (2 x 1.9 kN at equal torque) is not (docs/results.md)"}
  wheel_inertia_kgm2: {value: 5.10781, bounds: [2.0, 10.0], source: "calibrated: paper.yaml on 2026-12-15; rotor + gearhead about 2e-5 kg m2 reflected through (353*1.4)^2 = 2.44e5 gives about 5; weakly determined by the targets (std 6 kg m2): the Fig. 15 supervisor off-time picks it"}
  wheel_viscous_nms_per_rad: {value: 6.0, bounds: [1.0, 15.0], source: "estimate: gearhead drag of about 4.6 Nm at the wheel at 0.05 rad/s crawler rate (0.77 rad/s wheel speed), i.e. some 90 % efficiency at 42 Nm"}
  rolling_resistance_coeff: {value: 0.10461, bounds: [0.02, 0.15], source: "calibrated: paper.yaml on 2026-12-15; well determined (std 0.005): the load level behind all four Table 6 limits, 3.7 kN at rest, i.e. 3wd+PID limited near xi 0.89 and 2wd above 1 (docs/results.md); nylon wheels with embedded sand grains and a 5.2 deg shaft misalignment scrub"}
  viscous_friction_ns_per_rad: {value: 100.0, bounds: [0.0, 500.0], source: "estimate: small drive viscous friction (5 N at 0.05 rad/s)"}
  rolling_smoothing_rad_s: {value: 0.005, source: "estimate: smooth sign of rolling friction near standstill (10 % of the reference rate)"}
  slip_speed_floor_m_s: {value: 0.001, source: "estimate: 4 % of the 2.7 cm/s contact speed at 0.05 rad/s; guards Eq. 12 at standstill"}

clamp:
  drivetrain_angle_deg: {value: 116.0, source: "paper: Section 5.1 (measured beta, nominally 120)"}
  piston_force_n: {value: 12500.0, bounds: [8000.0, 16000.0], source: "estimate: hydraulic cylinder of 40 mm bore at 100 bar; gives wheel-pair forces of 9-11 kN, so 5 kN load cells saturate on some wheels (Fig. 8)"}
  l_1a_m: {value: 0.20, source: "estimate: arm joint A to wheel 1 contact line"}
  l_la_m: {value: 0.25, source: "estimate: arm joint A to the left link"}
  l_3b_m: {value: 0.20, source: "estimate: arm joint B to wheel 3 contact line (mirror of A)"}
  l_rb_m: {value: 0.25, source: "estimate: arm joint B to the right link (mirror of A)"}
  l_2c_m: {value: 0.15, source: "estimate: joint C to wheel 2 contact line"}
  l_rc_m: {value: 0.35, source: "estimate: joint C to the right link"}
  l_pc_m: {value: 0.12, source: "estimate: joint C to the piston line; with l_2c sets N2 = 0.8 F_P before gravity"}
  l_lc_m: {value: 0.35, source: "estimate: joint C to the left link (mirror of right)"}
  normal_force_reduction: {value: [0.1412, 0.0170, 0.0930], source: "paper: Table 2"}

drive:
  gear_internal: {value: 353.0, source: "paper: Section 2.1 / Eq. 1"}
  gear_shaft: {value: 1.4, source: "paper: Section 2.1 / Eq. 1 (shaft-to-shaft 15:21)"}
  torque_continuous_nm: {value: 42.0, source: "paper: Section 2.1 (continuous at the wheel shaft)"}
  torque_short_nm: {value: 54.0, source: "paper: Section 7 (3wd limit in simulation)"}
  torque_max_nm: {value: 84.0, source: "paper: Section 7 (2wd limit, the motors' maximum)"}

drivetrains:
  - drivetrain: 1
    node_id: {value: 5, source: "convention: lab CAN set-up (design card)"}
    direction: {value: 1, source: "guess: not measured yet; crawlerbench jog measures it and --out writes it"}
    polarity: {value: 0, source: "datasheet: EPOS4 default 0x3000:04 bit 0 = 0 (polarity normal); crawlerbench commission shows the drive's"}
  - drivetrain: 2
    node_id: {value: 6, source: "convention: lab CAN set-up (design card)"}
    direction: {value: 1, source: "guess: not measured yet; crawlerbench jog measures it and --out writes it"}
    polarity: {value: 0, source: "datasheet: EPOS4 default 0x3000:04 bit 0 = 0 (polarity normal); crawlerbench commission shows the drive's"}
  - drivetrain: 3
    node_id: {value: 7, source: "convention: lab CAN set-up (design card)"}
    direction: {value: 1, source: "guess: not measured yet; crawlerbench jog measures it and --out writes it"}
    polarity: {value: 0, source: "datasheet: EPOS4 default 0x3000:04 bit 0 = 0 (polarity normal); crawlerbench commission shows the drive's"}

wheels:
  - {b: 91.87, c: 0.07, d: 2.73, e: 1.01, source: "paper: Table 3, wheel 1"}
  - {b: 8.92, c: 1.94, d: 0.13, e: 0.79, source: "paper: Table 3, wheel 2"}
  - {b: 968.10, c: 0.98, d: 0.19, e: 1.00, source: "paper: Table 3, wheel 3"}

sensors:
  imu_rate_hz: {value: 43.0, source: "paper: Table 1"}
  imu_noise_var_rad2_s2: {value: 1.77e-6, source: "paper: Table 1"}
  encoder_rate_hz: {value: 50.0, source: "paper: Table 1"}
  encoder_noise_var_rad2: {value: 0.0, source: "paper: Table 1 (~0)"}
  torque_rate_hz: {value: 50.0, source: "paper: Table 1"}
  torque_noise_var_nm2: {value: 4.85e-8, source: "paper: Table 1"}

setups:
  1wd:
    driven: [2]
    torque_limit_nm: {value: 84.0, source: "paper: Section 7 (motor maximum; 1wd was never tested)"}
    open_loop_torque_nm: {value: 84.0, source: "paper: Section 7"}
    description: motor on drivetrain 2 only (the original hydraulic layout)
  2wd:
    driven: [1, 3]
    torque_limit_nm: {value: 84.0, source: "paper: Section 7 (2wd motors get 84 Nm)"}
    open_loop_torque_nm: {value: 84.0, source: "paper: Section 8 (CT value)"}
    description: motors on drivetrains 1 and 3
  3wd:
    driven: [1, 2, 3]
    torque_limit_nm: {value: 54.0, source: "paper: Section 7 (3wd motors get 54 Nm)"}
    open_loop_torque_nm: {value: 54.0, source: "paper: Section 8 (CT value)"}
    description: motors on drivetrains 1, 2 and 3

controllers:
  rate_hz: {value: 50.0, source: "paper: Section 8 (50 Hz loop)"}
  pid:
    kp: {value: 2436.0, source: "paper: Table 4"}
    ki: {value: 1241.0, source: "paper: Table 4"}
    kd: {value: -1.006, source: "paper: Table 4"}
    n: {value: 552.8, source: "paper: Table 4"}
  slip:
    k: {value: 6.0, source: "paper: Table 5"}
    a: {value: 40.0, source: "paper: Table 5"}
    rho_r: {value: 20.0, source: "paper: Table 5"}
    desired_slip: {value: 0.07, source: "paper: Table 5 / Eq. 28"}
    observer_time_constant_s: {value: 0.03, source: "paper: Table 5"}
    supervisor_on: {value: 0.10, source: "paper: Eq. 14"}
    supervisor_off: {value: 0.05, source: "paper: Eq. 14"}
    switching: sign
    boundary_layer: {value: 0.05, bounds: [0.02, 0.20], source: "estimate: slip-error width of the saturation band (boundary switching only); 0.02 is narrower than the discrete loop tolerates on wheel 2 (rho/phi vs R_w*dF/dlambda at 50 Hz) and lost surface range, 0.05 keeps the sign law's range with a third of its chattering (docs/results.md)"}
    transfer_time_constant_s: {value: 0.0401035, bounds: [0.02, 0.20], source: "calibrated: paper.yaml on 2026-12-15; bumpless hand-over PID <-> slip law, about two 50 Hz samples; only its combination with rate_filter_time_s is determined (correlation -1.00)"}
    rate_filter_time_s: {value: 0.0479019, bounds: [0.0, 0.20], source: "calibrated: paper.yaml on 2026-12-15; complementary filter of the IMU rate against the slowest wheel for the slip estimate: about 0.05 s removes the Table 1 gyro noise and the 43 Hz hold lag that trip the 0.10 supervisor (docs/slip-controller.md); only its combination with transfer_time_constant_s is determined"}

can:
  interface: socketcan
  channel: can0
  bitrate: {value: 1000000, source: "datasheet: EPOS4 factory default 1 Mbit/s"}
  master_node_id: {value: 1, source: "convention: the bench's own heartbeat ID, unused by drives and IMU"}
  master_heartbeat_ms: {value: 100, source: "estimate: sent by the control loop"}
  drive_heartbeat_ms: {value: 100, source: "estimate: 0x1017 on each drive"}
  drive_consumer_timeout_ms: {value: 300, source: "estimate: 3 missed master heartbeats stop the drives (0x1016)"}
  master_consumer_timeout_ms: {value: 300, source: "estimate: 3 missed drive heartbeats stop the run"}
  sdo_timeout_s: {value: 0.5, source: "estimate: generous for a 1 Mbit/s bus"}
  stale_cycles: {value: 5, source: "estimate: 5 cycles without a TPDO is a lost drive"}
  transition_timeout_s: {value: 0.5, source: "estimate: one CiA 402 state change takes a few cycles; 0.5 s is generous"}
  bring_up_timeout_s: {value: 5.0, source: "estimate: from NMT start to torque streaming on all drives"}
  quick_stop_timeout_s: {value: 2.0, source: "estimate: 8000 rpm on the EPOS4's 10000 rpm/s quick-stop deceleration (0x6085) takes 0.8 s; 2 s is generous"}
  standstill_rpm: {value: 30.0, source: "estimate: 30 motor rpm = 0.006 rad/s at the wheel through 494:1, well below any trial speed"}
  drive:
    device_type: {value: 0x00020192, source: "datasheet: EPOS4 0x1000 (CiA 402 servo drive)"}
    vendor_id: {value: 0x000000FB, source: "datasheet: maxon vendor ID 0x1018:01"}
    product_code: {value: 0x65520000, source: "datasheet: EPOS4 50/15 0x1018:02"}
    revision: {value: null, source: "convention: any firmware revision is accepted"}
    motor_rated_torque_unm: {value: 85000, source: "estimate: 42 Nm continuous (paper) / (353*1.4) = 0.0850 Nm; 2000 per mille is then 84.01 Nm, so the 84 Nm limit goes out as 1999"}
    nominal_current_ma: {value: 2500, source: "estimate: a maxon EC motor of this size; chosen with the torque constant so that 0x3001:01 x 0x3001:05 / 1000 = 0x6076 exactly, as maxon drives hold it (was 3000 with 28300: 84900, not 85000); read it with crawlerbench commission"}
    torque_constant_unm_per_a: {value: 34000, source: "estimate: derived, 0x6076 / 0x3001:01 = 85000 uNm / 2.5 A; 0x6076 is the anchored value (42 Nm continuous, paper); read it with crawlerbench commission"}
    encoder_increments_per_rev: {value: 4096, source: "guess: 1024-count encoder, quadrature; read 0x3000:05 on the drive"}
    velocity_unit: {value: 0x00B44700, source: "datasheet: EPOS4 default velocity unit rpm"}
    comm_loss_action: {value: 3, source: "datasheet: 0x6007 = 3, quick stop on lost heartbeat"}
  imu_node_id: {value: 120, source: "convention: lab CAN set-up (design card)"}
  imu_stale_s: {value: 0.2, source: "estimate: about 9 missed IMU samples at 43 Hz; judged as 0.2 s x loop rate cycles"}
  imu:
    kind: canopen-tpdo
    can_id: 0x1F8
    byte_offset: 4
    dtype: int16
    scale: 1.0e-4
    unit: rad_s
    sign: 1
    bias_rad_s: 0.0
    source: "guess: CANopen-style TPDO1 of node 120 with gyro x, y, z as int16 at 1e-4 rad/s; a candump of the real sensor settles it"
