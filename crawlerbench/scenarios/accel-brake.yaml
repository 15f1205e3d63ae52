schema_version: 1
name: accel-brake
description: >-
  Identification run for `crawlerbench fit` (3wd, --ctrl open-loop): accelerate and brake so that each wheel's slip
  sweeps up its curve and past its peak. Two 7.5 s phases: a 0 to 54 Nm ramp drives the crawler up to speed, then a
  low-friction patch grows under wheel 2 (phase 1) or wheels 1 and 3 (phase 2) until the wheel loses grip and spins;
  then -54 Nm brakes and reverses the crawler (the braking branch) and 0 Nm lets rolling resistance stop it. On the
  uniform NOM surface the 3wd limit of 54 Nm never takes a wheel past its peak (docs/identify.md).
surface_case: other
source: "estimate: designed on the model (docs/identify.md); the paper fitted Table 3 from accelerate/brake runs (Section 5.2)"
duration_s: 15.0
start_angle_rad: -1.1
reference_rad_s: 0.05
member_elevation_rad: 0.0
clamping_force_scale: 1.0
surface:
  by: time
  schedule:
    - {at: 0, xi: [1, 1, 1]}
    - {at: 3, xi: [1, 1, 1]}
    - {at: 3.15, xi: [1, 0.975, 1]}
    - {at: 3.3, xi: [1, 0.95, 1]}
    - {at: 3.45, xi: [1, 0.925, 1]}
    - {at: 3.6, xi: [1, 0.9, 1]}
    - {at: 3.75, xi: [1, 0.875, 1]}
    - {at: 3.9, xi: [1, 0.85, 1]}
    - {at: 4.05, xi: [1, 0.825, 1]}
    - {at: 4.2, xi: [1, 0.8, 1]}
    - {at: 4.35, xi: [1, 0.775, 1]}
    - {at: 4.5, xi: [1, 0.75, 1]}
    - {at: 4.65, xi: [1, 0.725, 1]}
    - {at: 4.8, xi: [1, 0.7, 1]}
    - {at: 4.95, xi: [1, 0.675, 1]}
    - {at: 5.1, xi: [1, 0.65, 1]}
    - {at: 5.25, xi: [1, 0.625, 1]}
    - {at: 5.4, xi: [1, 0.6, 1]}
    - {at: 7, xi: [1, 1, 1]}
    - {at: 10, xi: [1, 1, 1]}
    - {at: 10.125, xi: [0.975, 1, 0.975]}
    - {at: 10.25, xi: [0.95, 1, 0.95]}
    - {at: 10.375, xi: [0.925, 1, 0.925]}
    - {at: 10.5, xi: [0.9, 1, 0.9]}
    - {at: 10.625, xi: [0.875, 1, 0.875]}
    - {at: 10.75, xi: [0.85, 1, 0.85]}
    - {at: 10.875, xi: [0.825, 1, 0.825]}
    - {at: 11, xi: [0.8, 1, 0.8]}
    - {at: 11.125, xi: [0.775, 1, 0.775]}
    - {at: 11.25, xi: [0.75, 1, 0.75]}
    - {at: 11.375, xi: [0.725, 1, 0.725]}
    - {at: 11.5, xi: [0.7, 1, 0.7]}
    - {at: 11.625, xi: [0.675, 1, 0.675]}
    - {at: 11.75, xi: [0.65, 1, 0.65]}
    - {at: 11.875, xi: [0.625, 1, 0.625]}
    - {at: 12, xi: [0.6, 1, 0.6]}
    - {at: 12.125, xi: [0.575, 1, 0.575]}
    - {at: 12.25, xi: [0.55, 1, 0.55]}
    - {at: 12.375, xi: [0.525, 1, 0.525]}
    - {at: 12.5, xi: [0.5, 1, 0.5]}
  source: "estimate: a low-friction patch grows under wheel 2 (xi2 1 -> 0.6, 3-5.4 s), then under wheels 1 and 3 (xi1 = xi3 1 -> 0.5, 10-12.5 s), while the crawler drives at 54 Nm: each wheel walks up its curve and past its peak at speed; the fit divides by xi*N"
torque_schedule:
  - {at_s: 0, torque_nm: 0}
  - {at_s: 0.3, torque_nm: 0}
  - {at_s: 0.4, torque_nm: 2.7}
  - {at_s: 0.5, torque_nm: 5.4}
  - {at_s: 0.6, torque_nm: 8.1}
  - {at_s: 0.7, torque_nm: 10.8}
  - {at_s: 0.8, torque_nm: 13.5}
  - {at_s: 0.9, torque_nm: 16.2}
  - {at_s: 1, torque_nm: 18.9}
  - {at_s: 1.1, torque_nm: 21.6}
  - {at_s: 1.2, torque_nm: 24.3}
  - {at_s: 1.3, torque_nm: 27}
  - {at_s: 1.4, torque_nm: 29.7}
  - {at_s: 1.5, torque_nm: 32.4}
  - {at_s: 1.6, torque_nm: 35.1}
  - {at_s: 1.7, torque_nm: 37.8}
  - {at_s: 1.8, torque_nm: 40.5}
  - {at_s: 1.9, torque_nm: 43.2}
  - {at_s: 2, torque_nm: 45.9}
  - {at_s: 2.1, torque_nm: 48.6}
  - {at_s: 2.2, torque_nm: 51.3}
  - {at_s: 2.3, torque_nm: 54}
  - {at_s: 6, torque_nm: -54}
  - {at_s: 6.8, torque_nm: 0}
  - {at_s: 7.8, torque_nm: 0}
  - {at_s: 7.9, torque_nm: 2.7}
  - {at_s: 8, torque_nm: 5.4}
  - {at_s: 8.1, torque_nm: 8.1}
  - {at_s: 8.2, torque_nm: 10.8}
  - {at_s: 8.3, torque_nm: 13.5}
  - {at_s: 8.4, torque_nm: 16.2}
  - {at_s: 8.5, torque_nm: 18.9}
  - {at_s: 8.6, torque_nm: 21.6}
  - {at_s: 8.7, torque_nm: 24.3}
  - {at_s: 8.8, torque_nm: 27}
  - {at_s: 8.9, torque_nm: 29.7}
  - {at_s: 9, torque_nm: 32.4}
  - {at_s: 9.1, torque_nm: 35.1}
  - {at_s: 9.2, torque_nm: 37.8}
  - {at_s: 9.3, torque_nm: 40.5}
  - {at_s: 9.4, torque_nm: 43.2}
  - {at_s: 9.5, torque_nm: 45.9}
  - {at_s: 9.6, torque_nm: 48.6}
  - {at_s: 9.7, torque_nm: 51.3}
  - {at_s: 9.8, torque_nm: 54}
  - {at_s: 13.8, torque_nm: -54}
  - {at_s: 14.5, torque_nm: 0}
