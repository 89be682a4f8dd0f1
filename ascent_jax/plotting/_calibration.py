"""Figures of a calibration: the observations against the model, and the residuals."""

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from ..model import R_EARTH_KM
from ._style import save

_QUANTITIES = (("x_km", "downrange x (km)", lambda s: s.x_km),
               ("r_km", "altitude h (km)", lambda s: s.r_km - R_EARTH_KM),
               ("V_kms", "speed V (km/s)", lambda s: s.V_kms),
               ("gamma_deg", "flight-path angle γ (deg)", lambda s: np.rad2deg(s.gamma_rad)))


def plot_calibration_fit(observations, fitted, start, path, *, title: str) -> str:
    """Each measured quantity against time: the observations (with 1σ bars), the flights with
    the starting parameters (dashed) and with the fitted ones (solid), one colour per flight.
    `fitted`, `start`: batched Flights flown with n_save > 0 (`fitted_flights`)."""
    measured = np.isfinite(observations.values)
    cols = [k for k in range(4) if measured[:, k].any()]
    fig, axes = plt.subplots(len(cols), 1, figsize=(8, 2.6 * len(cols)), sharex=True,
                             constrained_layout=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for row, k in enumerate(cols):
        ax = axes[row, 0]
        name, label, of = _QUANTITIES[k]
        for f in range(len(observations.labels)):
            c = colours[f % len(colours)]
            for flights, style in ((start, "--"), (fitted, "-")):
                tr = flights.trajectory.flat()
                t = np.asarray(tr.t_s)[f]
                y = np.asarray(of(tr.state))[f]
                ax.plot(t, y, style, color=c, lw=1.0 if style == "-" else 0.8,
                        label=observations.labels[f] if (row == 0 and style == "-") else None)
            sel = (observations.flight == f) & measured[:, k]
            v = observations.values[sel, k] - (R_EARTH_KM if name == "r_km" else 0.0)
            ax.errorbar(observations.t_s[sel], v, yerr=observations.sigma[sel, k], fmt="o",
                        color=c, ms=3, capsize=2)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time t (s)")
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{title}\nobservations (points, 1σ), start (dashed), fitted (solid)")
    return save(fig, path)


def plot_calibration_residuals(result, observations, path, *, title: str) -> str:
    """Normalised residuals (model − obs)/σ of every measurement, before (start parameters)
    and after the fit, on a symmetric log scale."""
    measured = np.isfinite(observations.values)
    fig, ax = plt.subplots(figsize=(9, 4), constrained_layout=True)
    idx = np.arange(observations.n)
    markers = ("s", "o", "^", "D")
    for k, (name, _, _) in enumerate(_QUANTITIES):
        sel = measured[:, k]
        if not sel.any():
            continue
        ax.plot(idx[sel], result.start_residuals[sel, k], markers[k], mfc="none",
                color="tab:gray", label=f"{name} start")
        ax.plot(idx[sel], result.residuals[sel, k], markers[k], color="tab:blue",
                label=f"{name} fitted")
    ax.axhspan(-1, 1, color="tab:green", alpha=0.15, label="±1σ")
    ax.set_yscale("symlog", linthresh=1.0)
    # Observations are counted: whole-number ticks only.
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("observation (row of the observations, from 0)")
    ax.set_ylabel("(model − obs) / σ")
    ax.set_title(f"{title}: χ²/dof {result.chi2_per_dof:.3g} (start "
                 f"{np.nansum(result.start_residuals**2) / max(result.dof, 1):.3g}), "
                 f"{', '.join(map(str, result.conditions)) or result.status}")
    ax.grid(True, alpha=0.3)
    # Below the axes: residuals fill the whole height, so any place inside covers some.
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize=7, ncol=5)
    return save(fig, path)


def plot_apsides_against_coast(coasts_s, curves, path) -> str:
    """Periapsis and apoapsis radius against the coast after stage-1 burnout; `curves` maps a label
    to (rp_km, ra_km), one value per coast."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    styles = ("ko", "-", "--", "-.", ":")
    for k, (label, (rp, ra)) in enumerate(curves.items()):
        st = styles[k % len(styles)]
        a1.plot(coasts_s, rp, st, label=label, ms=4)
        a2.plot(coasts_s, ra, st, label=label, ms=4)
    for ax, name in ((a1, "periapsis radius rp (km)"), (a2, "apoapsis radius ra (km)")):
        ax.axhline(R_EARTH_KM, color="tab:brown", lw=0.8, label=f"R_E = {R_EARTH_KM:g} km")
        ax.set_xlabel("coast after stage-1 burnout (s)")
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    a1.legend(fontsize=7)
    fig.suptitle("1D+2B+3C: orbit at t_final against coast")
    return save(fig, path)
