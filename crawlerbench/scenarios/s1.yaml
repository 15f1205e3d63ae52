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
steps:
  before:
    - id: motors
      text: "Mount motors on drivetrains {driven} only ({setup}); any other drivetrain runs free"
      mechanical: "motors: drivetrains {driven}"
    - id: surface
      text: "Fit the smooth painted test surface (S1) where the wheels will run"
      mechanical: "surface: smooth painted (S1)"
    - id: clamping_pressure
      text: "Set the clamping piston to its nominal pressure and read the gauge"
      kind: value
      unit: bar
      min: 90
      max: 110
      default: 100
      mechanical: "clamping: nominal pressure"
    - id: start_position
      text: "Place the crawler at the start angle, {start_angle_deg} deg ({start_angle_rad} rad) from the bottom"
    - id: clear
      text: "Check the member and the crawler's path are clear of people and tools"
  after:
    - id: wheel_spin
      text: "Did any wheel visibly spin on the surface?"
      kind: yes-no
    - id: notes
      text: "Anything else you saw or heard (noises, chatter, the crawler stopping)"
      kind: note
      default: ""
limits:
  - metric: distance_rad
    min: 0.4
    unit: rad
    source: "paper: Table 7: on S1 3wd covered 1.43-1.55 rad and 2wd 0.29-0.49 rad; the simulator's 3wd covers 0.75-1.82 rad while its 2wd slips from the start (0.12-0.30 rad). 0.4 rad of the 1.0 rad reference separates driving from slipping in place"
  - metric: mean_abs_slip
    max: 0.5
    unit: "-"
    source: "estimate: the simulator's 3wd slips 0.04-0.05 on S1, its 2wd 0.25-0.97; past 0.5 the wheels spin more than they roll (the lab's 2wd on S1, Table 7: 0.78-0.89)"
  - metric: iae
    max: 0.02
    unit: rad/s
    ctrls: [pid, slip]
    source: "estimate: the simulator's 3wd tracks with 0.006-0.013 rad/s mean error on S1, its 2wd 0.035-0.042; 0.02 rad/s is 40 % of the reference. Open loop does not track, so it has no IAE limit"
  - metric: loop.lateness_p99_ms
    max: 10.0
    unit: ms
    source: "convention: half the 20 ms period of the 50 Hz loop (Table 7 ran at 50 Hz)"
