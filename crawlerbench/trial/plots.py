"""Trial plots like the paper's Figs. 16-18: velocity vs reference, slip per wheel, torque per wheel."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .smoothing import moving_average


def _pyplot():
    """matplotlib (Agg, no display) imported on first use: it costs a quarter second at start-up."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt




def plot_trial(signals: dict[str, np.ndarray], out_dir: Path, title: str, driven: list[int],
               paths: list[Path] | None = None) -> list[Path]:
    """Write velocity.png, slip.png and torque.png into out_dir; return their paths.

    Each is written whole or not at all; ``paths`` (when given) fills as each one is written, so a
    caller knows which plots exist when a later one fails (full disk)."""
    plt = _pyplot()
    out_dir = Path(out_dir)
    t = signals["t_s"]
    ref = signals["reference_rad_s"]
    paths = [] if paths is None else paths

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.fill_between(t, 0.8 * ref, 1.2 * ref, color="0.85", label="reference ±20 %")
    ax.plot(t, ref, "k--", lw=1, label="reference")
    ax.plot(t, signals["crawler_rate_rad_s"], lw=0.8, alpha=0.5, label="crawler rate (IMU)")
    ax.plot(t, moving_average(signals["crawler_rate_rad_s"]), lw=1.5, label="50-sample average")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("crawler velocity [rad/s]")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out_dir / "velocity.png"))

    for kind, ylabel, fname in (
        ("slip", "slip λ [-]", "slip.png"),
        ("torque_cmd_nm", "wheel torque [Nm]", "torque.png"),
    ):
        fig, ax = plt.subplots(figsize=(8, 3.5))
        for w in (1, 2, 3):
            if w not in driven:
                continue
            y = signals[f"wheel{w}_{kind}"]
            ax.plot(t, moving_average(y), lw=1.2, label=f"wheel {w} (50-sample average)")
            if kind == "torque_cmd_nm" and f"wheel{w}_torque_meas_nm" in signals:
                ax.plot(t, signals[f"wheel{w}_torque_meas_nm"], lw=0.6, alpha=0.4, label=f"wheel {w} measured")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.legend(loc="best", fontsize=8)
        ax.grid(alpha=0.3)
        paths.append(_save(fig, out_dir / fname))
    return paths


def _save(fig, path: Path) -> Path:
    """Render in memory, then one atomic write: a full disk leaves no half PNG (the error names the file)."""
    import io

    from .record import write_atomic

    plt = _pyplot()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    try:
        write_atomic(path, buf.getvalue())
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    return path
