"""One motor's burn: thrust and chamber pressure against time."""

import matplotlib.pyplot as plt
import numpy as np

from ._style import save


def plot_motor(record, title: str, fh) -> None:
    """Thrust (N) and, for a grain motor, chamber pressure (MPa) against time since ignition
    (s), from a `motor --json` record (`ascent_jax.cli._motor.JSON_KEYS`), written to `fh`."""
    panels = 1 if record["pressure_Pa"] is None else 2
    fig, axes = plt.subplots(panels, 1, figsize=(7.0, 2.8 * panels + 0.6), sharex=True,
                             constrained_layout=True, squeeze=False)
    t = np.asarray(record["t_s"], dtype=float)
    # Zero before the first knot and after the last: drawn so that ignition and burnout show.
    t_plot = np.concatenate([[t[0]], t, [t[-1]]])

    def framed(y):
        return np.concatenate([[0.0], np.asarray(y, dtype=float), [0.0]])

    axes[0, 0].plot(t_plot, framed(record["thrust_N"]), lw=1.5)
    axes[0, 0].set_ylabel("thrust (N)")
    if panels == 2:
        p = framed(record["pressure_Pa"]) / 1e6
        axes[1, 0].plot(t_plot, p, lw=1.5, color="C3")
        axes[1, 0].set_ylabel("chamber pressure (MPa)")
    axes[-1, 0].set_xlabel("time since ignition (s)")
    for ax in axes[:, 0]:
        ax.grid(True, alpha=0.3)
        ax.set_ylim(bottom=0.0)
    fig.suptitle(title)
    save(fig, fh)
