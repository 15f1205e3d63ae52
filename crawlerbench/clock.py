"""Wall-clock timestamps for records, campaigns and reports: one format, UTC, to the second.

Ground floor like errors.py (imports nothing from crawlerbench). Durations and loop timing never
use this: they use time.monotonic / perf_counter in runtime/.
"""

from __future__ import annotations

import datetime as dt


def utc_now_iso() -> str:
    """Now as ISO 8601 UTC with seconds, e.g. ``2026-12-15T20:45:27+00:00``."""
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
