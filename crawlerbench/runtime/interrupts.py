"""Signals as one mechanism, by phase: what SIGINT, SIGTERM, SIGHUP and SIGQUIT do at each moment of a run.

One handler for all four is installed before anything is opened (``interrupt_guard``); the run marks
where it is (``guard.enter(phase)``) and the phase decides what a signal does:

- ``validate``, ``open``, ``bring-up``, ``after-steps``, ``plots``, ``between``: raise ``Interrupted`` (a
  KeyboardInterrupt) where the program is, so a blocking SDO or a prompt is cut short; the runner's
  handlers then stop the drives (where they were touched) and write the record.
- ``loop``: request a stop; the loop leaves at the next cycle into the safe stop (a cycle is never cut
  in half).
- ``claim`` (the run folder is made), ``safe-stop``, ``record``: note it; the folder, the orderly stop
  and the record are finished first.

A second signal while the drives are live (bring-up, loop, the stop itself) means zero torque and
disable voltage at once, unconfirmed: inside the orderly stop it raises ``EmergencyStop`` there; before
it, it is a flag that ``stop_drives`` obeys (an exception raised between two statements of a ``finally``
could skip the stop itself). Every signal is kept (``events``) for the record,
and any of them makes the exit code 130. In a campaign the guard is shared by all trials, and the
campaign never starts another trial after one.

Test hooks (environment; never needed in use): ``CRAWLERBENCH_PHASE_LOG=FILE`` appends each phase
as it is entered; ``CRAWLERBENCH_PHASE_HOLD=PHASE:S[,PHASE:S]`` waits S seconds at a hold point, so a
test can send a signal inside a short phase. Hold points exist only where no drive is live: on entry
to ``open``, ``record`` and ``plots``, and at the end of ``safe-stop`` (after the drives are off).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass

INTERRUPTED = "interrupted"
TERMINATED = "terminated"
SIGNALS: tuple[int, ...] = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT")
                                 if hasattr(signal, n))
RAISE, STOP, NOTE = "raise", "stop", "note"
PHASE_MODES = {"validate": RAISE, "claim": NOTE, "open": RAISE, "bring-up": RAISE, "loop": STOP, "safe-stop": NOTE,
               "record": NOTE, "after-steps": RAISE, "plots": RAISE, "between": RAISE}
HOLD_POINTS = ("open", "safe-stop", "record", "plots", "between")
PHASE_LOG_ENV = "CRAWLERBENCH_PHASE_LOG"
PHASE_HOLD_ENV = "CRAWLERBENCH_PHASE_HOLD"


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def reason_for(signum: int) -> str:
    """The record's stop_reason for a signal: Ctrl-C is the operator's interrupt, the rest terminate."""
    return INTERRUPTED if signum == signal.SIGINT else TERMINATED


class Interrupted(KeyboardInterrupt):
    """A signal turned into an exception where the program was (a KeyboardInterrupt, so that every
    existing ``except KeyboardInterrupt`` treats SIGTERM, SIGHUP and SIGQUIT as it treats Ctrl-C)."""

    def __init__(self, signum: int, phase: str):
        super().__init__(f"{signal_name(signum)} during {phase}")
        self.signum = signum
        self.phase = phase

    @property
    def reason(self) -> str:
        return reason_for(self.signum)


class EmergencyStop(Interrupted):
    """A second signal while the drives are live: cut torque and disable at once."""


@dataclass(frozen=True)
class SignalEvent:
    signum: int
    phase: str
    t_s: float  # since the trial (or the guard) began

    @property
    def reason(self) -> str:
        return reason_for(self.signum)

    def as_dict(self) -> dict:
        return {"signal": signal_name(self.signum), "phase": self.phase, "t_s": round(self.t_s, 3)}


class InterruptGuard:
    """The one handler of INT, TERM, HUP and QUIT; ``phase`` decides what a signal does (module doc)."""

    def __init__(self) -> None:
        self.phase = "validate"
        self.events: list[SignalEvent] = []  # this trial's signals
        self.event_records: list[dict] = []  # the same, as the record keeps them (a new list per trial)
        self.all_events: list[SignalEvent] = []  # every signal since the guard was installed
        self.stop: object | None = None  # runtime.loop.StopRequest of the running loop
        self.drives_live = False  # drives may be enabled: a second signal means "off, now"
        self.emergency_requested = False  # a second signal came: stop_drives disables at once
        self.stopping = False  # inside stop_drives' orderly stop, where a second signal may raise
        self.emergency = False  # EmergencyStop raised (never twice)
        self._t0 = time.monotonic()
        self._holds = _parse_holds(os.environ.get(PHASE_HOLD_ENV, ""))
        self._log = os.environ.get(PHASE_LOG_ENV) or None
        self._held: set[str] = set()
        self._trials_begun = 0

    def begin_trial(self, stop: object | None = None) -> None:
        """A new trial: its own signal list; raises at once if the guard's owner was already signalled."""
        if self._trials_begun:
            self.hold("between")  # between two trials of a campaign: no drive is live
        self._trials_begun += 1
        if self.all_events:
            first = self.all_events[0]
            raise Interrupted(first.signum, "between")
        self.events, self.event_records = [], []
        self.stop, self.drives_live, self.emergency = stop, False, False
        self.emergency_requested = self.stopping = False
        self._held = set()
        self._t0 = time.monotonic()
        self.enter("validate")

    def enter(self, phase: str) -> None:
        self.phase = phase
        self._note(phase)
        if self.events and phase in ("bring-up", "loop"):
            # a signal whose exception Python swallowed (raised inside a weakref callback or __del__ is
            # only printed): the trial never goes further on. Normally the exception ended the phase before.
            if phase == "loop" and self.stop is not None:
                self.stop.request(self.events[0].reason, signal_name(self.events[0].signum))  # type: ignore[attr-defined]
            else:
                raise Interrupted(self.events[0].signum, phase)
        if phase in ("open", "record", "plots"):
            self.hold(phase)

    def hold(self, point: str) -> None:
        """Wait at a hold point when CRAWLERBENCH_PHASE_HOLD asks (tests only; never where drives are live)."""
        seconds = self._holds.get(point, 0.0)
        if point in HOLD_POINTS and seconds > 0 and not self.drives_live and point not in self._held:
            self._held.add(point)  # once per trial
            self._note(f"hold {point}")
            time.sleep(seconds)

    def _note(self, line: str) -> None:
        """One line (with the wall-clock time) in CRAWLERBENCH_PHASE_LOG, for a test in another process."""
        if self._log:
            with contextlib.suppress(OSError), open(self._log, "a", encoding="utf-8") as f:
                f.write(f"{line} {time.time():.3f} {os.getpid()}\n")

    def raise_pending(self) -> None:
        """Act now on a signal kept while a NOTE phase could not be cut (the run folder's claim)."""
        if self.events and PHASE_MODES.get(self.phase) == RAISE:
            raise Interrupted(self.events[0].signum, self.events[0].phase)

    @property
    def interrupted(self) -> bool:
        return bool(self.events)

    @property
    def first(self) -> SignalEvent | None:
        return self.events[0] if self.events else None

    def records(self) -> list[dict]:
        return [e.as_dict() for e in self.events]

    def handle(self, signum: int, frame: object = None) -> None:
        """The signal handler (main thread)."""
        event = SignalEvent(signum, self.phase, time.monotonic() - self._t0)
        self.events.append(event)
        self.event_records.append(event.as_dict())
        self.all_events.append(event)
        if len(self.events) >= 2 and self.drives_live and not self.emergency:
            self.emergency_requested = True
            if self.stopping:  # inside the orderly stop: cut it short (stop_drives catches this)
                self.emergency = True
                raise EmergencyStop(signum, self.phase)
            if self.stop is not None:
                self.stop.request(reason_for(signum), signal_name(signum))  # type: ignore[attr-defined]
            return  # elsewhere the first signal's exception or stop request is on its way to stop_drives
        mode = PHASE_MODES.get(self.phase, RAISE)
        if mode == STOP and self.stop is not None:
            self.stop.request(reason_for(signum), signal_name(signum))  # type: ignore[attr-defined]
            return
        if mode in (RAISE, STOP):
            raise Interrupted(signum, self.phase)


def _parse_holds(text: str) -> dict[str, float]:
    holds: dict[str, float] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, _, seconds = part.partition(":")
        with contextlib.suppress(ValueError):
            holds[name] = max(0.0, float(seconds))
    return holds


_active: InterruptGuard | None = None


@contextlib.contextmanager
def interrupt_guard() -> Iterator[InterruptGuard]:
    """Install the handler for INT, TERM, HUP and QUIT (main thread only), or join the one installed.

    Off the main thread no handler can be installed: the guard still tracks phases, signals keep
    Python's defaults there.
    """
    global _active
    if _active is not None:
        yield _active
        return
    guard = InterruptGuard()
    if threading.current_thread() is not threading.main_thread():
        yield guard
        return
    previous = {s: signal.getsignal(s) for s in SIGNALS}
    for s in SIGNALS:
        signal.signal(s, guard.handle)
    _active = guard
    try:
        yield guard
    finally:
        _active = None
        for s, handler in previous.items():
            signal.signal(s, handler)  # type: ignore[arg-type]
