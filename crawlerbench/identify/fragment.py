"""The profile fragment ``crawlerbench fit --out`` writes: a complete ``wheels:`` list ready to merge.

Fitted wheels carry ``source: "estimate: fitted by crawlerbench fit from <runs> on <date>, R²=..."``;
wheels that were not fitted keep the profile's entry and its source, so the list stays valid (three
entries) and replaces the profile's ``wheels:`` section as a whole.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

from ..config.profile import Profile
from .fit import WheelFit


def _num(x: float) -> str:
    return f"{float(x):.6g}"


def profile_fragment(fits: dict[int, WheelFit], base: Profile, runs: Sequence[str], date: str) -> str:
    """YAML text of the ``wheels:`` list (flow style, like the built-in profile)."""
    lines = [
        f"# crawlerbench fit: magic-formula wheels fitted from {len(runs)} run(s) on {date}.",
        f"# Replace the wheels: section of the profile ({base.name}) with this list.",
        "wheels:",
    ]
    for wheel in (1, 2, 3):
        f = fits.get(wheel)
        if f is None:
            w = base.wheels[wheel - 1]
            b, c, d, e, source = w.b, w.c, w.d, w.e, w.source
        else:
            b, c, d, e = (float(v) for v in f.params)
            source = (f"estimate: fitted by crawlerbench fit from {', '.join(runs)} on {date}, "
                      f"R²={f.r2:.3f}; slip stiffness " + (f"{f.slip_stiffness:.4g} ± {f.slip_stiffness_std:.2g}, "
                      if f.stiffness_resolved else f">= {f.stiffness_lower_bound:.3g} (not resolved), ") +
                      f"peak mu {f.peak_mu:.4g} ± {f.peak_mu_std:.2g} at slip {f.peak_slip:.4g} ± "
                      f"{f.peak_slip_std:.2g}" + ("" if f.passes_peak else " (data never passed the peak)"))
        lines.append(f"  - {{b: {_num(b)}, c: {_num(c)}, d: {_num(d)}, e: {_num(e)}, "
                     f"source: {json.dumps(source, ensure_ascii=False)}}}")
    return "\n".join(lines) + "\n"
