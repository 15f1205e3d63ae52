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
steps:
  before:
    - id: motors
      text: "Mount motors on drivetrains {driven} only ({setup}); any other drivetrain runs free"
      mechanical: "motors: drivetrains {driven}"
    - id: surface
      text: "Fit the rough painted test surface (NOM) where the wheels will run"
      mechanical: "surface: rough painted (NOM)"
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
    min: 0.5
    unit: rad
    source: "paper: Table 7: every 3wd trial on NOM covered 0.80-1.30 rad while 2wd stalled at 0.25-0.40 rad; the reference is 1.0 rad (0.05 rad/s for 20 s); the simulator's 3wd covers 0.90-2.16 rad, its 2wd stalls after 0.15-0.61 rad. Half the reference distance separates driving from stalling"
  - metric: mean_abs_slip
    max: 0.5
    unit: "-"
    source: "estimate: the simulator's 3wd slips 0.03 on NOM, its stalling 2wd 0.08 (slip control) to 0.96 (open loop); past 0.5 the wheels spin more than they roll (the lab's stalled 2wd trials, Table 7, had 0.66-0.73)"
  - metric: iae
    max: 0.02
    unit: rad/s
    ctrls: [pid, slip]
    source: "estimate: the simulator's 3wd tracks with 0.004-0.005 rad/s mean error on NOM, its stalling 2wd 0.020; 0.02 rad/s is 40 % of the reference. Open loop does not track, so it has no IAE limit. Table 7's IAE is Eq. 42 as printed, the record's iae_paper (50 x this at 50 Hz)"
  - metric: loop.lateness_p99_ms
    max: 10.0
    unit: ms
    source: "convention: half the 20 ms period of the 50 Hz loop (Table 7 ran at 50 Hz)"
