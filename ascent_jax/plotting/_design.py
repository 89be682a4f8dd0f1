"""Figures of the design studies: catalogue pick against optimised design, objective history,
payload trade.

Units: time s, downrange and altitude km, thrust kN, payload kg.
"""

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np

from ._style import (
    LEGEND,
    TARGET_APOGEE_ALT_KM,
    altitude_km,
    mark_target_altitudes,
    new_figure,
    save,
)
from ._thrust import thrust_rows

__all__ = ["plot_altitude_downrange", "plot_axial_trade", "plot_objective_history",
           "plot_payload_trade", "plot_thrust_time"]


def _flat(flight):
    traj = flight.trajectory
    if traj is None:
        raise ValueError("flight.trajectory = None; fly the design with n_save > 0")
    traj = traj.flat()
    return (np.asarray(traj.t_s), np.asarray(traj.state.x_km), np.asarray(traj.state.r_km),
            np.asarray(traj.thrust_kN))


def plot_altitude_downrange(flights: Mapping[str, object], path, *, title: str) -> str:
    """Altitude (km) against downrange (km) of labelled flights (each flown with n_save > 0),
    with the target's apsis altitudes.

    When one flight climbs far above the others (a catalogue start peaking near 1,800 km
    beside an optimised ascent to 200 km), a second panel zooms on the lowest flight's
    altitudes, so that the optimised trajectory is not squashed against the axis."""
    curves = {label: _flat(f) for label, f in flights.items()}
    peaks = [float(np.max(altitude_km(r))) for _, _, r, _ in curves.values()]
    zoom_top = 1.15 * max(TARGET_APOGEE_ALT_KM, min(peaks))
    zoom = max(peaks) > 2.0 * zoom_top
    fig, axes = plt.subplots(1, 2 if zoom else 1, figsize=(12.0 if zoom else 7.0, 4.8),
                             constrained_layout=True, squeeze=False)
    for ax in axes[0]:
        for label, (_, x, r, _) in curves.items():
            ax.plot(x, altitude_km(r), label=label)
        mark_target_altitudes(ax)
        ax.set_ylim(bottom=0.0)
        ax.set_xlabel("downrange x (km)")
        ax.set_ylabel("altitude h (km)")
        ax.grid(True, alpha=0.3)
    # Below the panels, not on them: inside, the box covers a trajectory's end (the catalogue
    # start ends top right, the optimised ascent bottom right).
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 4),
               **LEGEND)
    if zoom:
        axes[0, 0].set_title("whole flights")
        axes[0, 1].set_ylim(0.0, zoom_top)
        axes[0, 1].set_title(f"zoom on altitudes below {zoom_top:.0f} km")
        fig.suptitle(title)
    else:
        axes[0, 0].set_title(title)
    return save(fig, path)


def plot_thrust_time(flights: Mapping[str, object], path, *, title: str) -> str:
    """Thrust (kN) against time (s) of labelled flights (each flown with n_save > 0): one row
    per flight, one panel per burn, each zoomed on its burn (a stage burns 1–40 s of a 555 s
    flight), thrust on a symlog scale."""
    curves = {}
    for label, flight in flights.items():
        t, _, _, thrust = _flat(flight)
        curves[label] = (t, thrust)
    return thrust_rows(curves, path, title=title)


def plot_objective_history(histories: Mapping[str, Sequence[float]], path, *,
                           title: str = "objective history") -> str:
    """Residual distance |ρ| (km, log scale) per iteration of each labelled study."""
    fig, ax = new_figure(title, "iteration", "apsis residual |ρ| (km)")
    for label, hist in histories.items():
        h = np.asarray(hist, dtype=float)
        ax.semilogy(np.arange(h.size), np.maximum(h, 1e-6), label=label)
    ax.axhline(1.0, color="k", ls="--", lw=0.8, label="1 km (reach criterion on ra)")
    ax.legend(**LEGEND)
    return save(fig, path)


def plot_payload_trade(points, path) -> str:
    """The largest payload (kg) against the target's apoapsis altitude (km), periapsis 100 km;
    `points` are dicts with ra_alt_km, payload_kg, reached."""
    fig, ax = new_figure("Largest payload against the target's apoapsis (periapsis 100 km)",
                         "target apoapsis altitude (km)", "payload (kg)")
    alt = np.array([p["ra_alt_km"] for p in points], dtype=float)
    pay = np.array([np.nan if p["payload_kg"] is None else p["payload_kg"] for p in points])
    ok = np.array([bool(p["reached"]) for p in points])
    ax.plot(alt, pay, "-", color="tab:blue")
    ax.plot(alt[ok], pay[ok], "o", color="tab:blue", label="re-flown at rtol 1e-12: reached")
    if (~ok).any():
        ax.plot(alt[~ok], pay[~ok], "x", color="tab:red", label="not reached")
    for a, p in zip(alt, pay, strict=True):
        ax.annotate(f"{p:.1f}", (a, p), textcoords="offset points", xytext=(0, 6), ha="center",
                    fontsize=8)
    ax.legend(**LEGEND)
    return save(fig, path)


def plot_axial_trade(points, path) -> str:
    """The largest payload (kg) against the axial-load limit (g0), q ≤ 150 kPa; `points` are
    dicts with max_axial_g_limit, payload_kg, reached, within_limits."""
    fig, ax = new_figure("Largest payload against the axial-load limit (q ≤ 150 kPa)",
                         "axial-load limit (g0)", "payload (kg)")
    lim = np.array([p["max_axial_g_limit"] for p in points], dtype=float)
    pay = np.array([np.nan if p["payload_kg"] is None else p["payload_kg"] for p in points])
    ok = np.array([bool(p["reached"]) and bool(p["within_limits"]) for p in points])
    ax.plot(lim, pay, "-", color="tab:blue")
    ax.plot(lim[ok], pay[ok], "o", color="tab:blue",
            label="re-flown at rtol 1e-12: reached, within the limits")
    if (~ok).any():
        ax.plot(lim[~ok], pay[~ok], "x", color="tab:red", label="not reached or over a limit")
    for a, p in zip(lim, pay, strict=True):
        ax.annotate(f"{p:.1f}", (a, p), textcoords="offset points", xytext=(0, 6), ha="center",
                    fontsize=8)
    ax.legend(**LEGEND)
    return save(fig, path)
