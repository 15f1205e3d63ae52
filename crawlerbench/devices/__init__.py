"""The master side on the wire: what talks to the real drives and IMU (or to the simulator posing as them).

bench.py owns the devices of one trial and the single safe-stop path (zero torque, quick stop,
disable; every exit path goes through it); epos4.py drives one EPOS4 (SDO set-up checked against the
profile, cyclic torque over PDOs); cia402.py steps a drive's state machine one controlword per
cycle; imu.py / imu_codec.py read the IMU; watchers.py supervises heartbeats, EMCY and NMT; probe.py
and occupancy.py find out who answers before anything is enabled; units.py converts drive units.

What may change here: how the master talks CANopen, always with the drives' own protection left on
and nothing enabled before the configuration is validated. Protocol facts (indices, COB-IDs, PDO
layout, CiA 402 words) live in protocol/, not here.
"""
