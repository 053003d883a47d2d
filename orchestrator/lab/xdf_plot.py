"""One figure per trial of an XDF recording: the human's force F_h on top, under it the first
channel of each other stream on the same time axis (the session's clock); marker streams as
vertical lines, handshakes shaded."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from orchestrator.lab.xdf_trials import Attempt, Stream, cut

F_H_CHANNEL = "F_h"


def plot_trial(path: Path, attempt: Attempt, sensors: Stream | None,
               lab: list[Stream]) -> None:
    """Write the trial's figure to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = 1 + len(lab)
    fig, axes = plt.subplots(panels, 1, sharex=True, figsize=(9, 1.2 + 1.8 * panels),
                             squeeze=False)
    status = "completed" if attempt.completed else "not completed"
    fig.suptitle(f"trial {attempt.trial} - {attempt.controller or 'no controller'} "
                 f"({status})")
    start = attempt.start - attempt.lsl_offset_s
    end = attempt.end - attempt.lsl_offset_s
    top = axes[0][0]
    if sensors is not None and F_H_CHANNEL in sensors.labels:
        idx, samples = cut(sensors, attempt)
        top.plot(sensors.stamps[idx] - attempt.lsl_offset_s,
                 np.asarray(samples)[:, sensors.labels.index(F_H_CHANNEL)], lw=1)
    else:
        top.text(0.5, 0.5, "no handshake-sensors stream in the recording",
                 ha="center", va="center", transform=top.transAxes)
    top.set_ylabel("F_h (N)")
    for ax, stream in zip((row[0] for row in axes[1:]), lab, strict=True):
        idx, samples = cut(stream, attempt)
        t = stream.stamps[idx] - attempt.lsl_offset_s
        if stream.numeric:
            ax.plot(t, np.asarray(samples)[:, 0] if len(idx) else t, lw=0.6)
            ax.set_ylabel(f"{stream.name}\n{stream.labels[0]}", fontsize=8)
        else:
            for x in t:
                ax.axvline(x, color="tab:red", lw=0.8)
            ax.set_yticks([])
            ax.set_ylabel(f"{stream.name}\n(markers)", fontsize=8)
    for row in axes:
        for _n, a, b in attempt.handshakes:
            row[0].axvspan(a - attempt.lsl_offset_s, b - attempt.lsl_offset_s,
                           color="0.9", zorder=0)
    axes[-1][0].set_xlim(start, end)
    axes[-1][0].set_xlabel("session time t (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
