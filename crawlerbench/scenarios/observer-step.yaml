schema_version: 1
name: observer-step
description: Open-loop observer test (Fig. 14) - the available traction steps down by 500 N every 0.4 s from 1000 N.
surface_case: other
source: "paper: Section 6.3, Fig. 14"
duration_s: 1.2
start_angle_rad: -1.1
reference_rad_s: 0.05
surface:
  by: time
  schedule:
    - {at: 0.0, xi: 1.0}
traction_schedule:
  - {at_s: 0.0, force_n: 1000.0}
  - {at_s: 0.4, force_n: 500.0}
  - {at_s: 0.8, force_n: 0.0}
