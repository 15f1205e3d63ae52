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
steps:
  before:
    - id: motors
      text: "Mount motors on drivetrains {driven} only ({setup}); any other drivetrain runs free"
      mechanical: "motors: drivetrains {driven}"
    - id: surface
      text: "Fit the smooth painted test surface (S1, also used for S2) where the wheels will run"
      mechanical: "surface: smooth painted (S1)"
    - id: clamping_pressure
      text: "Reduce the clamping piston pressure by 40 % from nominal and read the gauge"
      kind: value
      unit: bar
      min: 54
      max: 66
      default: 60
      mechanical: "clamping: pressure -40 %"
    - id: start_position
      text: "Place the crawler at the start angle, {start_angle_deg} deg ({start_angle_rad} rad) from the bottom"
    - id: clear
      text: "Check the member and the crawler's path are clear of people and tools; with less clamping, keep a hand near the emergency stop"
  after:
    - id: wheel_spin
      text: "Did any wheel visibly spin on the surface?"
      kind: yes-no
    - id: notes
      text: "Anything else you saw or heard (noises, chatter, the crawler stopping or sliding back)"
      kind: note
      default: ""
limits:
  - metric: distance_rad
    min: 0.3
    unit: rad
    source: "paper: Table 7 and Section 8.2.2: on S2 3wd covered 0.20-1.10 rad and 2wd could not start; the simulator's 3wd covers 0.93 rad or more, its 2wd about 0.1 rad. 0.3 rad tells a crawler that drives from one that cannot start"
  - metric: mean_abs_slip
    max: 0.5
    unit: "-"
    source: "estimate: the simulator's 3wd slips about 0.05 on S2, its 2wd 0.47-0.99; past 0.5 the wheels spin more than they roll (the lab's 3wd on S2, Table 7: 0.59-0.70)"
  - metric: iae
    max: 0.02
    unit: rad/s
    ctrls: [pid, slip]
    source: "estimate: the simulator's 3wd tracks with about 0.004 rad/s mean error on S2, its 2wd 0.044; 0.02 rad/s is 40 % of the reference. Open loop does not track, so it has no IAE limit"
  - metric: loop.lateness_p99_ms
    max: 10.0
    unit: ms
    source: "convention: half the 20 ms period of the 50 Hz loop (Table 7 ran at 50 Hz)"
