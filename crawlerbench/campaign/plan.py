"""The campaign plan: which trials, in the paper's order (Section 8.1), and where each one's folder goes."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..clock import utc_now_iso
from ..config import load_scenario
from ..config.scenario import Scenario
from ..errors import CrawlerbenchError

CAMPAIGN_FILE = "campaign.json"


TRIALS_DIR = "trials"


SURFACE_ORDER = ("NOM", "S1", "S2", "other")


class CampaignError(CrawlerbenchError):
    """A campaign that cannot start or continue for a reason the user can fix (one line, exit code)."""


@dataclass
class PlannedTrial:
    index: int
    name: str  # folder name under trials/
    setup: str
    ctrl: str
    scenario: str  # as given (built-in name or path)
    scenario_name: str
    surface_case: str
    repeat: int
    seed: int
    duration_s: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _surface_rank(case: str) -> int:
    return SURFACE_ORDER.index(case) if case in SURFACE_ORDER else len(SURFACE_ORDER)


def plan_campaign(setups: Sequence[str], ctrls: Sequence[str], scenarios: Sequence[str], repeat: int = 1,
                  seed: int = 0, duration_s: float | None = None) -> list[PlannedTrial]:
    """The trial order: surfaces as the paper (NOM, S1, S2, other), setups snaking, repeats together."""
    loaded: list[tuple[str, Scenario]] = [(s, load_scenario(s).doc) for s in scenarios]
    loaded.sort(key=lambda item: _surface_rank(item[1].surface_case))  # stable: given order within a case
    plan: list[PlannedTrial] = []
    order = list(setups)
    for spec, scn in loaded:
        if plan and plan[-1].setup in order:  # start where the crawler already is: fewer motor swaps
            order = [plan[-1].setup] + [s for s in order if s != plan[-1].setup]
        for setup in order:
            for ctrl in ctrls:
                for r in range(1, repeat + 1):
                    i = len(plan) + 1
                    suffix = f"-r{r}" if repeat > 1 else ""
                    plan.append(PlannedTrial(
                        index=i, name=f"{i:02d}-{scn.name}-{setup}-{ctrl}{suffix}", setup=setup, ctrl=ctrl,
                        scenario=spec, scenario_name=scn.name, surface_case=scn.surface_case, repeat=r,
                        seed=seed + r - 1, duration_s=float(duration_s if duration_s is not None else scn.duration_s),
                    ))
        order = list(reversed(order)) if len(order) > 1 else order
    return plan


def now_iso() -> str:
    """Campaign timestamps: the one UTC format (clock.utc_now_iso), kept under the name campaign code uses."""
    return utc_now_iso()
