"""A staged vehicle's figures: its optimal ascent (altitude, speed, mass and the steering
angles against time, one panel each, phases marked) and its dispersions (each element's miss)."""

import matplotlib.pyplot as plt
import numpy as np

from ..model import attitude_of
from ._style import LEGEND, save


def plot_staged_ascent(flight, planet, path, *, title=None) -> str:
    """Four panels of a `StagedFlight` flown with samples (n_save > 0): altitude (km), inertial
    speed (km/s), mass (t) and the thrust's pitch and heading (deg) against time (s), a dotted
    line at every phase boundary."""
    t = np.asarray(flight.t_samples)
    y = np.asarray(flight.y_samples)
    pitch, heading = (np.rad2deg(np.asarray(a)) for a in
                      attitude_of(flight.direction_samples, flight.y_samples[..., 0:3]))
    altitude = np.linalg.norm(y[..., 0:3], axis=-1) - float(planet.radius_km)
    speed = np.linalg.norm(y[..., 3:6], axis=-1)
    fig, axes = plt.subplots(2, 2, figsize=(10.0, 7.0), constrained_layout=True, sharex=True)
    fig.suptitle(title or "optimal ascent")
    panels = [(axes[0, 0], altitude, "altitude (km)"), (axes[0, 1], speed,
                                                        "inertial speed (km/s)"),
              (axes[1, 0], y[..., 6] / 1000.0, "mass (t)")]
    for ax, values, label in panels:
        for p in range(t.shape[0]):
            ax.plot(t[p], values[p], color="tab:blue", lw=1.2)
        ax.set_ylabel(label)
    ax = axes[1, 1]
    for p in range(t.shape[0]):
        ax.plot(t[p], pitch[p], color="tab:blue", lw=1.2, label="pitch" if p == 0 else None)
        ax.plot(t[p], heading[p], color="tab:orange", lw=1.2,
                label="heading (from north)" if p == 0 else None)
    ax.set_ylabel("thrust direction (deg)")
    ax.legend(**LEGEND)
    for ax in axes.ravel():
        for boundary in np.asarray(flight.t_s)[1:-1]:
            ax.axvline(boundary, color="k", ls=":", lw=0.7)
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    return save(fig, path)


_UNITS = {"a_km": "km", "e": "", "inclination_deg": "deg", "raan_deg": "deg",
          "argp_deg": "deg", "rp_km": "km", "ra_km": "km"}


def plot_staged_dispersion(result, path, *, title=None) -> str:
    """One histogram per element a staged Monte Carlo's target constrains (a
    `StagedMonteCarloResult`): each copy's miss (flown − target, in the element's unit), the
    tolerance band shaded, the inserted copies in green over the rest."""
    names = list(result.misses)
    fig, axes = plt.subplots(1, len(names), figsize=(3.4 * len(names), 3.6),
                             constrained_layout=True, squeeze=False)
    inserted = np.asarray(result.inserted)
    fig.suptitle(title or f"{result.n} dispersed copies: {int(inserted.sum())} inserted "
                 f"(P = {result.probability:.4f})")
    for ax, name in zip(axes[0], names, strict=True):
        miss = np.asarray(result.misses[name], dtype=float)
        ok = np.isfinite(miss)
        tol = result.tolerances[name]
        lo, hi = np.percentile(miss[ok], [0.5, 99.5]) if ok.any() else (-tol, tol)
        lo, hi = min(lo, -1.5 * tol), max(hi, 1.5 * tol)
        bins = np.linspace(lo, hi, 41)
        ax.axvspan(-tol, tol, color="tab:green", alpha=0.15, lw=0)
        ax.hist(np.clip(miss[ok & ~inserted], lo, hi), bins=bins, color="tab:gray",
                label="missed")
        ax.hist(np.clip(miss[ok & inserted], lo, hi), bins=bins, color="tab:green",
                label="inserted")
        unit = _UNITS[name]
        ax.set_xlabel(f"{name.removesuffix('_' + unit) if unit else name} miss"
                      f"{f' ({unit})' if unit else ''}")
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel("copies")
    axes[0][0].legend(**LEGEND)
    return save(fig, path)
