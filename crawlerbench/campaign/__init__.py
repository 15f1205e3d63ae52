"""Campaigns: the paper's physical test matrix (Table 7) as a sequence of scripted trials.

Order (paper Section 8.1): every setup and controller on NOM, then the test surfaces (S1, S2, then
any other scenario). Within a surface the setups follow a snake order (the setup of the previous
trial first) and each combination's repeats run back to back, so trials sharing a mechanical setup
are grouped and the operator is asked only for what changes (trial/steps.py carries the rest).

On disk (``DIR``): ``campaign.json`` (the plan, each trial's status, the summary) and
``trials/NN-<scenario>-<setup>-<ctrl>[-rK]/`` with the trial's record.json, signals.csv, trace and
plots. ``record.json`` is written atomically last, so it marks a finished trial: ``--resume``
skips those, moves a folder without one (a killed trial) aside as ``*.interrupted-N`` (never
deleting data) and runs it again; the summary is always rebuilt from the records on disk.

A failed trial (verdict or fault) does not stop the campaign, except a safety stop on hardware
(fault, limiter fault, exception, overruns, failed bring-up, an unconfirmed safe stop): then the
campaign pauses with the reason and asks the operator; with ``--no-input`` it stops, exit 1.
"""
