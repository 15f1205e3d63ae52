schema_version: 1
name: step-validation
description: Rotational model validation (Fig. 10) - 0 to 50 Nm torque step on every driven wheel at 3 s from -1.1 rad.
surface_case: NOM
source: "paper: Section 5.3, Fig. 10"
duration_s: 10.0
start_angle_rad: -1.1
reference_rad_s: 0.05
surface:
  by: time
  schedule:
    - {at: 0.0, xi: 1.0}
torque_schedule:
  - {at_s: 0.0, torque_nm: 0.0}
  - {at_s: 3.0, torque_nm: 50.0}
