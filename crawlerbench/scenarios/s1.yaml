schema_version: 1
name: s1
description: Smooth painted surface (S1), full clamping force.
surface_case: S1
source: "paper: Section 8.1 (S1 surface case)"
duration_s: 20.0
start_angle_rad: -1.1
reference_rad_s: 0.05
member_elevation_rad: 0.0
clamping_force_scale: 1.0
surface:
  by: time
  schedule:
    - {at: 0.0, xi: 0.88}
  source: "estimate: no curve was fitted on S1; xi = 0.88 is calibrated (docs/model.md) so that 3wd still drives with more slip than on NOM, 2wd slips from the start on S1 and cannot start on S2 (Table 7)"
