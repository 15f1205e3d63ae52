"""The fixed-rate loop and what it needs to keep time: the real-time part of a trial.

loop.py runs one cycle per period (read the bench, call the controller, command torque, record) and
ends every way a trial can end through the bench's safe stop; timing.py is the deadline clock,
lateness statistics and the overrun policy; realtime.py asks for SCHED_FIFO and a frozen GC;
signals.py records every cycle to signals.csv off the loop's thread; live.py is the operator's view.

What may change here: scheduling and recording, never so that a cycle can skip the stop checks. The
loop knows a bench and a controller through their interfaces only: nothing about trials or campaigns.
"""
