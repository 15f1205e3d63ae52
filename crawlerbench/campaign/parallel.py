"""Lock-step campaigns on every core (processes) or on a Dask cluster.

Only where nobody is asked anything: ``--plant sim --fast`` and ``--no-input`` (or scenarios without
operator steps). On hardware a campaign stays strictly serial: never two trials driving at once.

Each trial is seeded by the plan and writes its own folder, so its record and signals do not depend on
the number of workers. The operator steps a serial run would carry from one trial to the next
(``--no-input`` defaults, "unchanged" mechanical state) are replayed here in plan order before the
trials start, so each worker's record lists the same answers and sources as the serial run.
campaign.json is written by this (the parent) process only, after each finished trial.
Ctrl-C: pending trials are not started, running workers get SIGTERM (a safe stop, recorded as
``terminated``, re-run on ``--resume``). On Dask, trials already running finish on their workers, and
the trial folders must be on a file system the workers share with this machine.
"""

from __future__ import annotations

import copy
import signal
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import as_completed as futures_completed
from concurrent.futures import wait as futures_wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..config import load_profile, load_scenario
from ..trial.executor import DASK_MISSING, default_workers
from ..trial.records import TrialRecord
from ..trial.runner import RunOptions, run_trial
from .plan import CampaignError, PlannedTrial
from .run import now_iso  # wherever run.py takes its UTC timestamps from

Stop = tuple[str, str, int]
GRACE_S = 3.0  # after Ctrl-C, the running trials' time to stop safely and write their record
INTERRUPTED: Stop = ("interrupted", "interrupted: trials not started were left; continue with --resume", 130)


@dataclass(frozen=True)
class TrialJob:
    """Everything a worker needs for one trial (picklable: no callables of the parent)."""

    planned: PlannedTrial
    run: RunOptions
    mechanical_state: dict
    last_trial: str | None


@dataclass
class Outcome:
    """What a worker hands back: the record, or why the trial did not run (a campaign stop)."""

    name: str
    stop: Stop | None
    exit_code: int
    record: dict | None
    wall_s: float
    started_at: str


def wants_parallel(workers: int, dask: str | None) -> bool:
    return dask is not None or workers != 1


def _has_steps(spec: str) -> bool:
    steps = load_scenario(spec).doc.steps
    return bool(steps.before or steps.after)


def parallel_refusal(opts: Any) -> str | None:
    """Why these options may not run trials side by side (None: they may)."""
    opt = "--dask" if opts.dask is not None else f"--workers {opts.workers}"
    if opts.plant != "sim" or not opts.fast:
        return (f"{opt}: trials run side by side only with --plant sim --fast (a campaign on hardware runs one "
                "trial at a time); use --workers 1")
    if not opts.no_input and any(_has_steps(s) for s in opts.scenarios):
        return f"{opt}: the scenarios have operator steps: pass --no-input to take their defaults, or use --workers 1"
    return None


def choose_workers(opts: Any, workers: int | None, dask: str | None) -> tuple[int, str | None]:
    """(workers, dask) for the CLI: default all cores where trials may run side by side, else 1."""
    if workers is not None and workers < 0:
        raise CampaignError(f"--workers: expected an integer >= 0 (0: all cores), found {workers}")
    if dask is not None and workers not in (None, 0, 1):
        raise CampaignError("--dask: runs on the cluster's workers: drop --workers")
    if workers is None and dask is None:
        probe = replace(opts, workers=2, dask=None)
        return (default_workers() if parallel_refusal(probe) is None else 1), None
    if dask is not None:
        try:
            import dask.distributed
        except ImportError:
            raise CampaignError(DASK_MISSING) from None
    n = default_workers() if workers in (None, 0) else workers
    if dask is not None or n > 1:
        why = parallel_refusal(replace(opts, workers=n, dask=dask))
        if why is not None:
            raise CampaignError(why)
    return n, dask


def _quiet(_text: str) -> None:
    """A worker's own lines are not printed (the parent prints one line per finished trial)."""


def plan_jobs(opts: Any, todo: list[PlannedTrial], run_options: Callable[[PlannedTrial], RunOptions],
              ) -> tuple[list[TrialJob], Stop | None]:
    """The jobs in plan order with the step state a serial run would have before each; a stop where the
    serial run would stop (a step that needs an operator)."""
    from ..trial.steps import StepRunner, StepsAborted

    profile = load_profile(opts.profile).doc
    replay = StepRunner(no_input=True)
    jobs: list[TrialJob] = []
    for p in todo:
        scen = load_scenario(p.scenario).doc
        run = replace(run_options(p), confirm=None, say=_quiet, steps=None, live=False)
        jobs.append(TrialJob(p, run, copy.deepcopy(replay.mechanical_state), replay.last_trial))
        replay.trial_name = p.name
        try:
            replay.before(scen, profile, p.setup, p.ctrl, float(opts.duration_s or scen.duration_s))
        except StepsAborted as exc:
            jobs.pop()
            return jobs, ("stopped", f"{p.name}: {exc}", 130)
    return jobs, None


def run_job(job: TrialJob) -> Outcome:
    """One trial in a worker (top level: it is pickled by name)."""
    from ..trial.steps import StepRunner
    from .run import _start_failure

    steps = StepRunner(no_input=True)
    steps.mechanical_state, steps.last_trial, steps.trial_name = job.mechanical_state, job.last_trial, job.planned.name
    started, t0 = now_iso(), time.monotonic()
    try:
        result = run_trial(replace(job.run, steps=steps))
    except (KeyboardInterrupt, EOFError, Exception) as exc:
        return Outcome(job.planned.name, _start_failure(job.planned, exc), 2, None, 0.0, started)
    record = result.record if isinstance(result.record, dict) else TrialRecord.of(result.record).model_dump()
    return Outcome(job.planned.name, None, result.exit_code, record, time.monotonic() - t0, started)


def _worker_init() -> None:
    """Idle workers ignore Ctrl-C (the parent decides); a worker whose parent died stops safely (SIGTERM)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


Backend = tuple[Callable[[TrialJob], Any], Callable[[list], Iterator[Any]], Callable[[list], None]]


@contextmanager
def _processes(n: int) -> Iterator[Backend]:
    pool = ProcessPoolExecutor(max_workers=n, initializer=_worker_init)

    def abort(futures: list) -> None:
        procs = list((getattr(pool, "_processes", None) or {}).values())  # shutdown forgets them
        pool.shutdown(wait=False, cancel_futures=True)
        futures_wait([f for f in futures if not f.done()], timeout=GRACE_S)  # those Ctrl-C reached save
        for proc in procs:
            if proc.is_alive():
                proc.terminate()  # SIGTERM: the trial stops safely and records "terminated"

    try:
        yield (lambda job: pool.submit(run_job, job)), futures_completed, abort
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


@contextmanager
def _dask(address: str) -> Iterator[Backend]:
    try:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed
    except ImportError:
        raise CampaignError(DASK_MISSING) from None
    client: Any = Client(address, set_as_default=False)
    try:
        yield ((lambda job: client.submit(run_job, job, pure=False)),
               (lambda futures: dask_completed(futures, loop=client.loop)),
               lambda futures: client.cancel(futures))
    finally:
        client.close()


def backend(workers: int, dask: str | None, n_jobs: int) -> Any:
    if dask is not None:
        return _dask(dask)
    return _processes(max(1, min(workers if workers > 0 else default_workers(), n_jobs)))


def run_jobs(jobs: list[TrialJob], workers: int, dask: str | None,
             on_outcome: Callable[[Outcome], Stop | None]) -> Stop | None:
    """Run the jobs, ``on_outcome`` in this process as each ends; the first stop cancels the trials not
    yet started (running ones end by themselves); Ctrl-C terminates the running ones too."""
    stop: Stop | None = None
    with backend(workers, dask, len(jobs)) as (submit, completed, abort):
        futures = [submit(job) for job in jobs]
        try:
            for fut in completed(futures):
                if fut.cancelled():
                    continue
                this = on_outcome(fut.result())
                if this is not None and stop is None:
                    stop = this
                    for f in futures:
                        f.cancel()
                    if this[2] == 130:  # stopped by the operator: the running trials stop too
                        abort(futures)
                        break
        except KeyboardInterrupt:
            abort(futures)
            return INTERRUPTED
        except BrokenProcessPool:  # a worker was killed from outside
            abort(futures)
            return stop or ("stopped", "a worker process died; its trial is re-run on --resume", 1)
    return stop


def _on_outcome(opts: Any, hooks: Any, doc: Any, numbers: dict, ran: list[str]) -> Callable[[Outcome], Stop | None]:
    from .run import _after_trial, _save

    def handle(o: Outcome) -> Stop | None:
        if o.stop is not None or o.record is None:
            return o.stop
        t, p = doc.trial(o.name), next(p for p in numbers["todo"] if p.name == o.name)
        rec = TrialRecord.of(o.record)
        t.status, t.verdict, t.stop_reason, t.exit_code = "finished", rec.verdict, rec.stop_reason, o.exit_code
        t.wall_s, t.started_at, t.finished_at = round(o.wall_s, 3), o.started_at, now_iso()
        _save(Path(opts.out), doc)
        ran.append(o.name)
        numbers["n"] += 1
        hooks.trial_started(p, numbers["n"], len(doc.trials))
        hooks.trial_finished(p, o.record, o.wall_s)
        return _after_trial(opts, hooks, p, t, rec, Path(opts.out))[0]

    return handle


def run_parallel(opts: Any, hooks: Any, doc: Any, todo: list[PlannedTrial], done_before: int,
                 run_options: Callable[[PlannedTrial], RunOptions]) -> tuple[Stop, list[str]]:
    """The campaign's remaining trials side by side; (stop, trials run in plan order) as the serial run."""
    why = parallel_refusal(opts)
    if why is not None:
        raise CampaignError(why)
    jobs, replay_stop = plan_jobs(opts, todo, run_options)
    ran: list[str] = []
    numbers = {"n": done_before, "todo": todo}
    stop = run_jobs(jobs, opts.workers, opts.dask, _on_outcome(opts, hooks, doc, numbers, ran)) if jobs else None
    order = {p.name: p.index for p in todo}
    ran.sort(key=order.__getitem__)
    return stop or replay_stop or ("complete", "", 0), ran
