"""Operator steps of a scripted trial: instructions before / after it, answers validated and recorded.

A field operator in gloves answers with few keys: Enter confirms or takes the shown default, ``y`` /
``n`` answer a yes-no, a value may carry its unit ("4.5 bar"), and ``abort`` at any step before
the trial stops it before anything moved. A wrong answer is explained in one line and asked again.
With ``--no-input`` nothing is ever read from stdin: every step takes the scenario's ``default``.

Within a campaign one ``StepRunner`` lives across trials and remembers the mechanical state of the
last trial (the rendered ``mechanical`` keys of its steps): a step whose key the previous trial
already had is not asked again, its answer is carried over and recorded with ``source: carried``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TextIO

from rich.console import Console
from rich.text import Text

from ..clock import utc_now_iso
from ..config.profile import Profile
from ..config.scenario import OperatorStep, Scenario
from ..errors import Interrupted

ABORT_WORDS = ("abort", "a", "q", "quit", "stop")
YES_WORDS = ("y", "yes", "j", "ja", "true", "1")
NO_WORDS = ("n", "no", "nein", "false", "0")
CONFIRM_WORDS = ("", "y", "yes", "ok", "done", "d", "j", "ja")


class StepsAborted(Interrupted):
    """The operator aborted at a step before the trial (or a --no-input step cannot be confirmed)."""

    def __init__(self, step_id: str, message: str):
        super().__init__(message)
        self.step_id = step_id


def _join_drivetrains(driven: list[int]) -> str:
    names = [str(d) for d in driven]
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


def step_context(scenario: Scenario, profile: Profile, setup: str, ctrl: str, duration_s: float) -> dict[str, str]:
    """The values a step's {placeholders} take (config/scenario.py STEP_PLACEHOLDERS), pre-formatted."""
    return {
        "setup": setup, "ctrl": ctrl, "scenario": scenario.name,
        "driven": _join_drivetrains(list(profile.setup(setup).driven)),
        "start_angle_rad": f"{scenario.start_angle_rad:g}",
        "start_angle_deg": f"{math.degrees(scenario.start_angle_rad):.0f}",
        "duration_s": f"{duration_s:g}", "reference_rad_s": f"{scenario.reference_rad_s:g}",
    }


def steps_for(steps: list[OperatorStep], setup: str, ctrl: str) -> list[OperatorStep]:
    """The steps that apply to this setup and controller."""
    return [s for s in steps if (s.setups is None or setup in s.setups) and (s.ctrls is None or ctrl in s.ctrls)]


def parse_value(raw: str, step: OperatorStep) -> float:
    """A number for a value step, optionally followed by the step's unit; ValueError says what is wrong."""
    text = raw.strip().replace(",", ".")
    unit = step.unit or ""
    if unit and text.lower().endswith(unit.lower()):
        text = text[: -len(unit)].strip()
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"expected a number in {unit}, found {raw.strip()!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"expected a finite number in {unit}, found {raw.strip()!r}")
    if step.min is not None and value < step.min:
        raise ValueError(f"expected at least {step.min:g} {unit}, found {value:g} {unit}")
    if step.max is not None and value > step.max:
        raise ValueError(f"expected at most {step.max:g} {unit}, found {value:g} {unit}")
    return value


class Prompter:
    """Asks one step on the terminal and returns a validated answer (re-asks until it is valid)."""

    def __init__(self, console: Console | None = None, stream: TextIO | None = None):
        self.console = console or Console(highlight=False)
        self.stream = stream  # None: the terminal (builtin input); tests pass a StringIO

    def _read(self, prompt: str) -> str:
        if self.stream is None:
            return self.console.input(Text(prompt))  # EOFError at the end of input, like input()
        self.console.print(prompt, end="", markup=False, highlight=False)
        line = self.stream.readline()
        if not line:
            raise EOFError
        return line.rstrip("\r\n")

    def _abort_check(self, step: OperatorStep, raw: str) -> None:
        if raw.strip().lower() in ABORT_WORDS and step.kind != "note":
            raise StepsAborted(step.id, f"aborted by the operator at step '{step.id}'")

    def ask(self, step: OperatorStep, text: str, index: int, total: int, when: str) -> object:
        self.console.print(Text(f"\nStep {index}/{total} {when} the trial ", style="bold cyan") + Text(f"({step.id})",
                                                                                                  style="dim"))
        self.console.print(Text(text, style="bold"))
        while True:
            if step.kind == "confirm":
                raw = self._read("  [Enter] = done, 'abort' = stop before anything moves: ")
                self._abort_check(step, raw)
                if raw.strip().lower() in CONFIRM_WORDS:
                    return True
                self.console.print("  [yellow]press Enter when done, or type abort[/]")
            elif step.kind == "yes-no":
                hint = "" if step.default is None else f" [Enter] = {'yes' if step.default else 'no'},"
                raw = self._read(f"  y / n,{hint} 'abort' = stop: ")
                self._abort_check(step, raw)
                word = raw.strip().lower()
                if word in YES_WORDS:
                    return True
                if word in NO_WORDS:
                    return False
                if word == "" and step.default is not None:
                    return bool(step.default)
                self.console.print("  [yellow]answer y or n[/]")
            elif step.kind == "value":
                bounds = ""
                if step.min is not None or step.max is not None:
                    lo = "" if step.min is None else f"{step.min:g}"
                    hi = "" if step.max is None else f"{step.max:g}"
                    bounds = f" [{lo} .. {hi}]"
                hint = "" if step.default is None else f", [Enter] = {step.default:g}"  # type: ignore[str-format]
                raw = self._read(f"  value in {step.unit}{bounds}{hint}: ")
                self._abort_check(step, raw)
                if raw.strip() == "" and step.default is not None:
                    return float(step.default)  # type: ignore[arg-type]
                try:
                    return parse_value(raw, step)
                except ValueError as exc:
                    self.console.print(f"  [yellow]{exc}[/]")
            else:  # note
                hint = "" if not step.default else f" [Enter] = {step.default!r}"
                raw = self._read(f"  note{hint} (Enter = none): ")
                return raw.strip() or (step.default or "")


class StepRunner:
    """The operator steps of trials: asked on a terminal, or the defaults with ``no_input``."""

    def __init__(self, no_input: bool, prompter: Prompter | None = None,
                 say: Callable[[str], None] | None = None,
                 pause: Callable[[], None] | None = None, resume: Callable[[], None] | None = None):
        if not no_input and prompter is None:
            raise ValueError("a Prompter is needed unless no_input")
        self.no_input = no_input
        self.prompter = prompter
        self.say = say or (lambda _t: None)
        self._pause, self._resume = pause, resume  # e.g. stop a progress bar while prompting
        self.mechanical_state: dict[str, dict] = {}  # rendered key -> answer entry of the last trial
        self.last_trial: str | None = None  # name of the trial the state comes from
        self.trial_name: str | None = None  # set by a campaign before each trial
        self.interrupted = False  # Ctrl-C / end of input during the after-steps

    def forget_mechanical_state(self) -> None:
        """After a resume or an operator pause nobody knows what was changed by hand: ask everything."""
        self.mechanical_state = {}
        self.last_trial = None

    def _entry(self, step: OperatorStep, when: str, text: str, mech: str | None) -> dict:
        return {"id": step.id, "when": when, "kind": step.kind, "text": text, "unit": step.unit,
                "mechanical": mech, "answer": None, "source": None, "at": None}

    def _default(self, step: OperatorStep, entry: dict) -> None:
        if step.kind == "confirm" and step.default is False:
            raise StepsAborted(step.id, f"step '{step.id}' needs an operator (its default is not to confirm); "
                                        "run without --no-input")
        entry["answer"] = True if step.kind == "confirm" else (
            step.default if step.default is not None else ("" if step.kind == "note" else None))
        entry["source"] = "default" if entry["answer"] is not None else "unanswered"
        entry["at"] = utc_now_iso()

    def _run(self, steps: list[OperatorStep], when: str, ctx: dict[str, str], carry: bool,
             entries: list[dict]) -> list[dict]:
        """Fill ``entries`` (one per step, in order) as the answers come, so an interruption keeps them."""
        todo: list[tuple[OperatorStep, dict]] = []
        for step in steps:
            mech = step.mechanical.format(**ctx) if step.mechanical else None
            entry = self._entry(step, when, step.text.format(**ctx), mech)
            entries.append(entry)
            prev = self.mechanical_state.get(mech) if (carry and mech) else None
            if prev is not None and prev.get("id") == step.id:
                entry.update(answer=prev["answer"], source="carried", at=prev.get("at"),
                             carried_from=prev.get("carried_from") or self.last_trial)
            else:
                todo.append((step, entry))
        if not todo:
            return entries
        if self.no_input:
            for step, entry in todo:
                self._default(step, entry)
            carried = [e["id"] for e in entries if e["source"] == "carried"]
            self.say(f"[steps] {when} (--no-input): " + ", ".join(f"{s.id}={e['answer']!r}" for s, e in todo)
                     + (f"; unchanged: {', '.join(carried)}" if carried else ""))
            return entries
        assert self.prompter is not None
        if self._pause:
            self._pause()
        try:
            for i, (step, entry) in enumerate(todo, 1):
                entry["answer"] = self.prompter.ask(step, entry["text"], i, len(todo), when)
                entry["source"], entry["at"] = "operator", utc_now_iso()
        finally:
            if self._resume:
                self._resume()
        return entries

    def before(self, scenario: Scenario, profile: Profile, setup: str, ctrl: str, duration_s: float) -> list[dict]:
        """Ask the before-steps (raises StepsAborted, KeyboardInterrupt or EOFError before anything moved)."""
        ctx = step_context(scenario, profile, setup, ctrl, duration_s)
        entries = self._run(steps_for(scenario.steps.before, setup, ctrl), "before", ctx, carry=True, entries=[])
        self.mechanical_state = {e["mechanical"]: e for e in entries if e["mechanical"]}
        self.last_trial = self.trial_name
        return entries

    def after(self, scenario: Scenario, profile: Profile, setup: str, ctrl: str, duration_s: float) -> list[dict]:
        """Ask the after-steps; never raises for the operator: the trial's record must still be written."""
        ctx = step_context(scenario, profile, setup, ctrl, duration_s)
        entries: list[dict] = []
        try:
            return self._run(steps_for(scenario.steps.after, setup, ctrl), "after", ctx, carry=False,
                             entries=entries)
        except (KeyboardInterrupt, EOFError, StepsAborted) as exc:
            self.interrupted = True
            for e in entries:
                if e["source"] is None:
                    e["source"] = "unanswered"
                    e["note"] = f"not answered: {type(exc).__name__}"
            return entries
