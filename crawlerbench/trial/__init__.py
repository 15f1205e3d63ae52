"""One trial, end to end, and what is computed from it.

runner.py: validate every input → choose the plant (hardware or simulated, never swapped behind the
operator's back) → run the loop on the bench → finish the record (record.py writes record.json
atomically). steps.py asks the operator's scenario steps; verdict.py turns limits into pass / fail /
aborted; metrics.py, plots.py and smoothing.py compute from signals.csv; simulate.py and sweep.py run
the model alone (no bus) for fast studies; chattering.py measures torque chattering.

What may change here: the pipeline's steps and what a record holds, keeping record.json's fields
(readers of old files must still work) and the rule that a trial's record is never lost or mixed.
"""
