"""protocol layer: CANopen / CiA 402 facts both sides of the wire share (object indices, COB-IDs, NMT,
the PDO plan and its struct formats, CiA 402 words and masks, raw SDO frames, bus load, the trace
checker). Pure: no bus, no clock, no I/O; the master (devices/) and the simulator (sim/) import it.
"""
