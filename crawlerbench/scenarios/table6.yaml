schema_version: 1
name: table6
description: The paper's 1 s simulation with the surface scale stepping down and back (Table 6, Fig. 15).
surface_case: other
source: "paper: Section 7, Table 6"
duration_s: 1.0
start_angle_rad: -1.1
reference_rad_s: 0.05
member_elevation_rad: 0.0
clamping_force_scale: 1.0
surface:
  by: time
  schedule:
    - {at: 0.0, xi: 1.33}
    - {at: 0.2, xi: 1.0}
    - {at: 0.4, xi: 0.9}
    - {at: 0.6, xi: 0.53}
    - {at: 0.8, xi: 1.0}
  source: "paper: Table 6"
