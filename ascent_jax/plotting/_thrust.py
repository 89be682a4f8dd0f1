"""Thrust against time with every burn visible: a stage burns 0.2–100 s of a 555 s flight, so
each burn gets its own panel, zoomed on it. Units: time s, thrust kN."""

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from ._style import colours, save


def burns(t_s, thrust_kN) -> list[tuple[float, float, float]]:
    """(ignition s, burnout s, peak thrust kN) of each burn of a sampled flight, in order.

    A burn is a run of consecutive samples with thrust > 0. The samples of a flight's coast
    phases have zero thrust even when the coast lasts 0 s, so back-to-back stages separate."""
    t = np.ravel(np.asarray(t_s, dtype=float))
    f = np.ravel(np.asarray(thrust_kN, dtype=float))
    on = np.concatenate([[False], f > 0.0, [False]])
    starts = np.flatnonzero(on[1:] & ~on[:-1])
    ends = np.flatnonzero(~on[1:] & on[:-1])  # one past the last burning sample
    out = []
    for a, b in zip(starts, ends, strict=True):
        # The burn lasts until the next sample (the burnout, where thrust drops to 0).
        t_end = t[b] if b < t.size else t[b - 1]
        out.append((float(t[a]), float(t_end), float(f[a:b].max())))
    return out


def kN(thrust_kN: float) -> str:
    """A thrust in kN for a title: whole kN from 100 kN, three digits below."""
    return f"{thrust_kN:,.0f} kN" if abs(thrust_kN) >= 100.0 else f"{thrust_kN:.3g} kN"


def thrust_panel(ax, t_s, thrust_kN, burn, *, color=None, lw=1.5, top_kN=None) -> None:
    """Thrust (kN, symlog) against time (s) on `ax`, zoomed on one `burn` of `burns()`, so
    that a 1 s burn of a 555 s flight is a block rather than a hairline. top_kN: the top of
    the thrust axis (default: twice the flight's peak thrust)."""
    t0, t1, _ = burn
    pad = max(0.12 * (t1 - t0), 0.4)
    t = np.ravel(np.asarray(t_s, dtype=float))
    f = np.ravel(np.asarray(thrust_kN, dtype=float))
    ax.step(t, f, where="post", color=color, lw=lw)
    ax.set_xlim(t0 - pad, t1 + pad)
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylim(0.0, 2.0 * float(np.nanmax(f)) if top_kN is None else top_kN)
    ax.grid(True, alpha=0.3)


def thrust_rows(curves: dict, path, *, title: str) -> str:
    """Thrust (kN) against time (s) of labelled flights: one row per flight, one panel per
    burn, each zoomed on its burn (a 1 s burn stays visible beside a 555 s flight).

    curves: {label: (t_s, thrust_kN)}: the samples of each whole flight (any shape)."""
    rows = {label: burns(t, f) for label, (t, f) in curves.items()}
    ncol = max([len(b) for b in rows.values()] + [1])
    fig = plt.figure(figsize=(3.6 * ncol, 2.6 * len(rows) + 0.5), constrained_layout=True)
    subs = np.atleast_1d(fig.subfigures(len(rows), 1))
    cols = colours()
    for k, (sub, (label, (t, f))) in enumerate(zip(subs, curves.items(), strict=True)):
        axes = np.atleast_1d(sub.subplots(1, ncol))
        for n, ax in enumerate(axes):
            if n >= len(rows[label]):
                ax.text(0.5, 0.5, f"no burn {n + 1}", transform=ax.transAxes, ha="center")
                ax.set_axis_off()
                continue
            b = rows[label][n]
            thrust_panel(ax, t, f, b, color=cols[k % len(cols)])
            ax.set_title(f"burn {n + 1}: {kN(b[2])} for {b[1] - b[0]:.2f} s "
                         f"(t = {b[0]:.2f}–{b[1]:.2f} s)",
                         fontsize=9)
            ax.set_xlabel("time t (s)")
        axes[0].set_ylabel("thrust T (kN)")
        sub.suptitle(label, fontsize=10, color=cols[k % len(cols)])
    fig.suptitle(title)
    return save(fig, path)
