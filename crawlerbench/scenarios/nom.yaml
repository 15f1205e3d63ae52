schema_version: 1
name: nom
description: Nominal rough surface (NOM), full clamping force, horizontal member, from the rest angle at 0.05 rad/s.
surface_case: NOM
source: "paper: Section 8.1 (NOM surface case)"
duration_s: 20.0
start_angle_rad: -1.1
reference_rad_s: 0.05
member_elevation_rad: 0.0
clamping_force_scale: 1.0
surface:
  by: time
  schedule:
    - {at: 0.0, xi: 1.0}
  source: "paper: Section 7 (xi = 1 is the rough surface of the Fig. 9 curves)"
