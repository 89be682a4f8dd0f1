"""The loads of flights against time, with their limits: dynamic pressure and axial load, and
the steering angle."""

from collections.abc import Mapping

import matplotlib.pyplot as plt
import numpy as np

from ._style import LEGEND, save

__all__ = ["plot_loads", "plot_steering"]


def _curves(flight):
    traj = flight.trajectory
    if traj is None or traj.q_kPa is None:
        raise ValueError("flight.trajectory has no loads; fly the design with n_save > 0")
    traj = traj.flat()
    return (np.asarray(traj.t_s), np.asarray(traj.q_kPa), np.asarray(traj.axial_g),
            np.asarray(traj.steering_deg))


def plot_loads(flights: Mapping[str, object], path, *, max_q_kPa=None, max_axial_g=None,
               title: str = "loads against time") -> str:
    """Dynamic pressure (kPa, top) and axial acceleration (g0, bottom) against time of
    labelled flights (flown with n_save > 0), with the limits as dashed lines."""
    fig, (aq, aa) = plt.subplots(2, 1, figsize=(8.0, 6.5), sharex=True, constrained_layout=True)
    # A limited flight's loads sit near the limits; an unlimited one's can be 30× higher: the
    # axes stop at 2.5× the limits, and a curve that leaves them says its peak in the legend.
    q_top = None if max_q_kPa is None else 2.5 * max_q_kPa
    a_top = None if max_axial_g is None else 2.5 * max_axial_g
    a_low = 0.0
    for label, f in flights.items():
        t, q, a, _ = _curves(f)
        aq.plot(t, q, label=_off_scale(label, q, q_top, "kPa"))
        aa.plot(t, a, label=_off_scale(label, a, a_top, "g0"))
        a_low = min(a_low, float(np.nanmin(a)))
    if max_q_kPa is not None:
        aq.axhline(max_q_kPa, color="k", ls="--", lw=1, label=f"limit {max_q_kPa:g} kPa")
    if max_axial_g is not None:
        aa.axhline(max_axial_g, color="k", ls="--", lw=1, label=f"limit {max_axial_g:g} g0")
    aq.set_ylabel("dynamic pressure q (kPa)")
    aa.set_ylabel("axial acceleration (g0)")
    aa.set_xlabel("time t (s)")
    for ax in (aq, aa):
        ax.grid(True, alpha=0.3)
        ax.legend(**LEGEND)
    if a_top is not None:
        aa.set_ylim(a_low - 0.05 * (a_top - a_low), a_top)
    if q_top is not None:
        aq.set_ylim(0.0, q_top)
    aq.set_title(title)
    return save(fig, path)


def _off_scale(label, values, top, unit):
    peak = float(np.nanmax(values))
    if top is None or peak <= top:
        return label
    return f"{label}: peak {peak:.4g} {unit}, off scale"


def plot_steering(flights: Mapping[str, object], path, *,
                  title: str = "steering angle against time") -> str:
    """The steering angle δ (deg, positive toward the vertical) against time while a motor
    burns, of labelled flights (flown with n_save > 0)."""
    fig, ax = plt.subplots(figsize=(8.0, 4.0), constrained_layout=True)
    for label, f in flights.items():
        t, _, _, d = _curves(f)
        burning = np.asarray(f.trajectory.flat().thrust_kN) > 0
        ax.plot(t, np.where(burning, d, np.nan), label=label)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("steering angle δ (deg, + toward the vertical)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(**LEGEND)
    return save(fig, path)
