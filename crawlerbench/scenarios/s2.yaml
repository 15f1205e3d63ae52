schema_version: 1
name: s2
description: Smooth surface (S1) with 40 % less clamping force (S2).
surface_case: S2
source: "paper: Section 8.1 (S2 = S1 with clamping force reduced by 40 %)"
duration_s: 20.0
start_angle_rad: -1.1
reference_rad_s: 0.05
member_elevation_rad: 0.0
clamping_force_scale: 0.6
surface:
  by: time
  schedule:
    - {at: 0.0, xi: 0.88}
  source: "estimate: the S1 surface scale (0.88, see s1.yaml); S2 differs only by clamping_force_scale 0.6"
