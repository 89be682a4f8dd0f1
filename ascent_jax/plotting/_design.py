"""Figures of the design studies (issue #5): catalogue pick vs optimised, objective history."""

from collections.abc import Mapping, Sequence

import numpy as np

from ._style import TARGET_APOGEE_ALT_KM, TARGET_PERIGEE_ALT_KM, altitude_km, new_figure, save


def _flat(flight):
    traj = flight.trajectory
    if traj is None:
        raise ValueError("flight.trajectory = None; fly the design with n_save > 0")
    traj = traj.flat()
    return (np.asarray(traj.t_s), np.asarray(traj.state.x_km), np.asarray(traj.state.r_km),
            np.asarray(traj.thrust_kN))


def _mark_target(ax):
    # The orbit's apsis altitudes: injection at apocentre sits on the upper line.
    ax.axhline(TARGET_APOGEE_ALT_KM, color="k", ls="--", lw=0.8,
               label=f"target apocentre {TARGET_APOGEE_ALT_KM:g} km")
    ax.axhline(TARGET_PERIGEE_ALT_KM, color="k", ls=":", lw=0.8,
               label=f"target pericentre {TARGET_PERIGEE_ALT_KM:g} km")


def plot_altitude_downrange(flights: Mapping[str, object], path, *, title: str) -> str:
    """Altitude (km) vs downrange (km) of labelled flights (each flown with n_save > 0)."""
    fig, ax = new_figure(title, "downrange x (km)", "altitude h (km)")
    for label, flight in flights.items():
        _, x, r, _ = _flat(flight)
        ax.plot(x, altitude_km(r), label=label)
    _mark_target(ax)
    ax.set_ylim(bottom=0.0)
    ax.legend(fontsize=8)
    return save(fig, path)


def plot_thrust_time(flights: Mapping[str, object], path, *, title: str) -> str:
    """Thrust (kN) vs time (s) of labelled flights; burnouts show as vertical drops."""
    fig, ax = new_figure(title, "time t (s)", "thrust T (kN)")
    for label, flight in flights.items():
        t, _, _, thrust = _flat(flight)
        ax.step(t, thrust, where="post", label=label)
    ax.set_yscale("symlog", linthresh=10.0)
    ax.legend(fontsize=8)
    return save(fig, path)


def plot_objective_history(histories: Mapping[str, Sequence[float]], path, *,
                           title: str = "objective history") -> str:
    """Residual distance |ρ| (km, log scale) per iteration of each labelled study."""
    fig, ax = new_figure(title, "iteration", "apsis residual |ρ| (km)")
    for label, hist in histories.items():
        h = np.asarray(hist, dtype=float)
        ax.semilogy(np.arange(h.size), np.maximum(h, 1e-6), label=label)
    ax.axhline(1.0, color="k", ls="--", lw=0.8, label="1 km (reach criterion on ra)")
    ax.legend(fontsize=8)
    return save(fig, path)


__all__ = ["plot_altitude_downrange", "plot_objective_history", "plot_thrust_time"]


def plot_payload_trade(points, path) -> str:
    """The largest payload (kg) against the target's apoapsis altitude (km), perigee 100 km;
    `points` are dicts with ra_alt_km, payload_kg, reached."""
    fig, ax = new_figure("Largest payload against the target's apoapsis (perigee 100 km)",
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
    ax.legend(fontsize=8)
    return save(fig, path)
