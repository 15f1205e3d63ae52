# The paper's facts about its simulation and the lab crawler that the simulated plant should
# reproduce (Uth et al. 2025). `crawlerbench calibrate --targets paper` fits the profile's bounded
# estimates to them; docs/results.md says which hold and why the others do not.
schema_version: 1
name: paper
description: Table 6 surface limits with the sign law, the 2wd stall on NOM, 1wd cannot climb, Fig. 15 supervisor timing.
seed: 0
sweep: {xi_min: 0.30, xi_max: 1.60, xi_step: 0.05, duration_s: 10.0, settle_s: 5.0}
targets:
  - {kind: surface_limit, setup: 2wd, controller: pid, xi: 1.33, tolerance: 0.05, switching: sign, source: "paper: Table 6"}
  - {kind: surface_limit, setup: 2wd, controller: slip, xi: 1.00, tolerance: 0.05, switching: sign, source: "paper: Table 6"}
  - {kind: surface_limit, setup: 3wd, controller: pid, xi: 0.90, tolerance: 0.05, switching: sign, source: "paper: Table 6"}
  - {kind: surface_limit, setup: 3wd, controller: slip, xi: 0.53, tolerance: 0.05, switching: sign, source: "paper: Table 6"}
  - kind: ordering
    quantity: surface_limit
    items: [3wd+slip, 3wd+pid, 2wd+slip, 2wd+pid]
    margin: 0.02
    weight: 3.0
    source: "paper: Table 6 / Section 7 (3wd + slip handles the widest range; one sweep grid step apart)"
  - {kind: stalls, setup: 2wd, controller: open-loop, scenario: nom, before_s: 8.5, tolerance_s: 2.0, source: "paper: Section 8.1 (2wd CT stalls at 8.5 s on NOM)"}
  - {kind: stalls, setup: 2wd, controller: pid, scenario: nom, before_s: 12.5, tolerance_s: 2.0, source: "paper: Section 8.1 (2wd PID stalls at 12.5 s on NOM)"}
  - {kind: stalls, setup: 2wd, controller: slip, scenario: nom, before_s: 18.0, tolerance_s: 2.0, source: "paper: Section 8.1 (2wd slip control stalls at 18 s on NOM)"}
  - {kind: tracks, setup: 3wd, controller: pid, scenario: nom, tolerance: 0.20, settle_s: 3.0, weight: 2.0, source: "paper: Section 6.1 (the PID holds 0.05 rad/s within 20 % on NOM)"}
  - {kind: travels, setup: 3wd, controller: slip, scenario: nom, at_least_rad: 0.8, tolerance_rad: 0.1, source: "paper: Table 7 (3wd covers 0.80-1.30 rad on NOM)"}
  - {kind: travels, setup: 1wd, controller: open-loop, scenario: nom, at_most_rad: 0.1, tolerance_rad: 0.1, source: "paper: Section 7 (1wd cannot overcome gravity, never tested)"}
  - {kind: supervisor, setup: 3wd, controller: slip, scenario: table6, on_s: 0.6, off_s: 0.8, tolerance_s: 0.1, weight: 2.0, ignore_before_s: 0.2, switching: sign, source: "paper: Section 7, Fig. 15 (supervisor on at 0.6 s, off at 0.8 s; the start from rest, where the saturated PID spins the wheels, is left out)"}
