"""Figures of the motor selection and the coast sweep (study Figs 11–21).

Units: time s, downrange and altitude km, radius km, thrust kN.
"""

import math

import matplotlib.pyplot as plt
import numpy as np

from ..model import R_EARTH_KM
from ._style import (
    LEGEND,
    TARGET_PERIGEE_ALT_KM,
    colours,
    mark_earth_radius,
    new_figure,
    save,
)
from ._thrust import burns, kN, thrust_panel, thrust_rows


def _candidate_label(code, picked, distances, notes):
    label = code + (" (picked)" if code == picked else "")
    if distances is not None and code in distances:
        d = distances[code]
        label += f", d = {d:,.0f} km" if math.isfinite(d) else ", d = ∞"
    if notes and notes.get(code):
        label += f" ({notes[code]})"
    return label


def stage_trajectories(curves: dict, stage: int, path, *, picked: str | None = None,
                       reference=None, distances=None, burnouts=None, notes=None) -> str:
    """Altitude (km) against downrange (km) of each candidate motor of `stage` (study
    Figs 11–13), with the reference trajectory they are scored against.

    curves: {code: (downrange_km, altitude_km)}; candidates that did not fly may be included.
    reference: (downrange_km, altitude_km) of the reference; drawn black, and a right panel
        zooms on its altitudes and the first 30 % of its downrange, where the candidates
        leave it.
    distances: {code: selection distance d, km} for the legend (inf: not scored).
    burnouts: {code: (x_km, h_km)} of the stage-`stage` burnout, where the score starts.
    notes: {code: short text} appended to a candidate's legend entry (e.g. an impact).
    """
    n_panels = 1 if reference is None else 2
    fig, axes = plt.subplots(1, n_panels, figsize=(6.5 * n_panels, 5.0),
                             constrained_layout=True, squeeze=False)
    cols = colours()
    for ax in axes[0]:
        for k, (code, (x, h)) in enumerate(curves.items()):
            c = cols[k % len(cols)]
            ax.plot(x, h, color=c, lw=2.4 if code == picked else 1.0,
                    label=_candidate_label(code, picked, distances, notes))
            if burnouts and code in burnouts:
                ax.plot(*burnouts[code], "o", color=c, ms=5, mec="k", mew=0.5)
        if reference is not None:
            ax.plot(*reference, color="k", ls="--", lw=1.8, label="reference trajectory")
        ax.set_xlabel("downrange x (km)")
        ax.set_ylabel("altitude h (km)")
        ax.grid(True, alpha=0.3)
    if burnouts:
        axes[0, 0].plot([], [], "o", color="w", mec="k", label=f"stage-{stage} burnout "
                        "(scored from here on)")
    axes[0, 0].set_title(f"Stage-{stage} candidates: whole flights")
    axes[0, 0].legend(loc="upper left", **LEGEND)
    if reference is not None:
        rx, rh = (np.asarray(a, dtype=float) for a in reference)
        axes[0, 1].set_xlim(0.0, 0.3 * rx.max())
        axes[0, 1].set_ylim(0.0, 1.6 * rh.max())
        axes[0, 1].set_title("zoom on the reference's first 30 % of downrange")
    fig.suptitle(f"Stage-{stage} candidates, the other stages at the picks; d: RMS altitude "
                 "difference from the reference after burnout")
    return save(fig, path)


def thrust_profiles(curves: dict, stage: int, path, *, picked: str | None = None,
                    notes=None) -> str:
    """Thrust (kN) against time (s) of each candidate of `stage` (study Figs 14–16): one
    panel per candidate, zoomed on its stage-`stage` burn (burns last 0.2–100 s of a 555 s
    flight), thrust on a symlog scale shared by the panels.

    curves: {code: (t_s, thrust_kN)}: the samples of the whole flight (any shape, flattened).
    notes: {code: short text} added to a panel's title (e.g. an impact)."""
    n = len(curves)
    nrow = math.ceil(n / 4)
    ncol = math.ceil(n / nrow)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.3 * ncol, 2.7 * nrow + 0.6),
                             sharey=True, constrained_layout=True, squeeze=False)
    cols = colours()
    top = 2.0 * max(float(np.nanmax(thrust)) for _, thrust in curves.values())
    for k, (code, (t, thrust)) in enumerate(curves.items()):
        ax = axes.flat[k]
        flown = burns(t, thrust)
        title = code + (" (picked)" if code == picked else "")
        if len(flown) >= stage:
            b = flown[stage - 1]
            thrust_panel(ax, t, thrust, b, color=cols[k % len(cols)],
                         lw=2.2 if code == picked else 1.5, top_kN=top)
            title += f": {kN(b[2])} for {b[1] - b[0]:.2f} s"
        else:
            ax.text(0.5, 0.5, f"no stage-{stage} burn", transform=ax.transAxes, ha="center")
        if notes and notes.get(code):
            title += f"\n{notes[code]}"
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("time t (s)")
    for ax in axes[:, 0]:
        ax.set_ylabel("thrust T (kN)")
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    fig.suptitle(f"Stage-{stage} candidates: thrust against time, zoomed on the stage-{stage} "
                 "burn (the other stages at the picks)")
    return save(fig, path)


def with_and_without_coast(curves: dict, path, *, kind: str, reference=None) -> str:
    """Trajectory (kind='trajectory', curves {label: (downrange_km, altitude_km)}) or thrust
    (kind='thrust', curves {label: (t_s, thrust_kN)} of whole flights) with and without the
    coast (study Figs 17, 18, 20, 21). reference: optional (downrange_km, altitude_km) of
    the reference trajectory, drawn with the trajectories."""
    if kind == "thrust":
        return thrust_rows(curves, path, title="1D+2B+3C: thrust against time with and "
                           "without the coast (one panel per burn)")
    fig, ax = new_figure("1D+2B+3C: altitude against downrange with and without the coast",
                         "downrange x (km)", "altitude h (km)")
    for label, (x, h) in curves.items():
        ax.plot(x, h, label=label)
    if reference is not None:
        ax.plot(*reference, color="k", ls="--", lw=1.5, label="reference trajectory")
    ax.set_ylim(bottom=0.0)
    ax.legend(**LEGEND)
    return save(fig, path)


def perigee_apogee_vs_coast(coast_s, rp_km, ra_km, path, *, study=None, best=None,
                            study_best=None) -> str:
    """Periapsis and apoapsis radius (km) at t_final against the coast after stage-1 burnout (s)
    (study Fig 19). study: (coast_s, rp_km, ra_km) of the study's Table 6 rows, drawn as
    markers; best, study_best: (coast_s, rp_km) of the best-periapsis coast, ours and the
    study's, marked with a star and a vertical line."""
    fig, ax = new_figure("1D+2B+3C: periapsis and apoapsis radius at t_final against the coast",
                         "coast after stage-1 burnout t_c1 (s)", "radius (km)",
                         figsize=(10.5, 5.0))
    ax.plot(coast_s, rp_km, color="tab:blue", label="rp (ours)")
    ax.plot(coast_s, ra_km, color="tab:orange", label="ra (ours)")
    if study is not None:
        c, rp, ra = (np.asarray(a) for a in study)
        ax.plot(c, rp, "o", color="tab:blue", mfc="none", ms=5, label="rp (study Table 6)")
        ax.plot(c, ra, "s", color="tab:orange", mfc="none", ms=5, label="ra (study Table 6)")
    for pt, colour, who in ((best, "tab:blue", "ours"), (study_best, "tab:red", "study")):
        if pt is not None:
            ax.axvline(pt[0], color=colour, lw=0.8, ls=":")
            ax.plot(*pt, "*", color=colour, ms=12, mec="k", mew=0.5,
                    label=f"best rp, {who}: {pt[1]:,.0f} km at {pt[0]:.1f} s")
    mark_earth_radius(ax)
    ax.axhline(R_EARTH_KM + TARGET_PERIGEE_ALT_KM, color="k", lw=0.8, ls="--",
               label=f"R_E + {TARGET_PERIGEE_ALT_KM:g} km (an orbit needs rp above)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), **LEGEND)
    return save(fig, path)
