"""Figures of a Monte Carlo dispersion run: apsides with the target box, histograms, a fan."""

import numpy as np

from ..model import R_EARTH_KM
from ._style import altitude_km, new_figure, save


def _apsides(result):
    rp = np.asarray(result.flight.orbit.rp_km, dtype=float)
    ra = np.asarray(result.flight.orbit.ra_km, dtype=float)
    ok = np.isfinite(ra) & np.isfinite(rp)
    return rp, ra, ok


def _box(ax, target, **kw):
    tol = float(target.ra_tol_km)
    ra_lo = float(target.ra_km) - tol - R_EARTH_KM
    ra_hi = float(target.ra_km) + tol - R_EARTH_KM
    rp_lo = float(target.rp_min_km) - R_EARTH_KM
    rp_hi = min(float(target.ra_km) + tol, ra_hi + R_EARTH_KM) - R_EARTH_KM
    ax.fill_between([ra_lo, ra_hi], rp_lo, rp_hi, color="tab:green", alpha=0.25, lw=0, **kw)
    ax.plot([ra_lo, ra_hi, ra_hi, ra_lo, ra_lo], [rp_lo, rp_lo, rp_hi, rp_hi, rp_lo],
            color="tab:green", lw=1.0)


def _central(values, lo=0.5, hi=99.5):
    """(low, high) of the central 99 % of finite values, widened a little."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return 0.0, 1.0
    a, b = np.percentile(v, [lo, hi])
    pad = 0.05 * max(b - a, 1.0)
    return a - pad, b + pad


def _bulk(values, fence=3.0):
    """(low, high) spanning the bulk of the finite values: the quartiles widened by `fence`
    interquartile ranges (Tukey's far-out fences), never beyond the data's own range, padded a
    little. A few far outliers (a nearly degenerate orbit with rp near 0) then do not squash
    the histogram of thousands of samples into three bins."""
    v = values[np.isfinite(values)]
    if v.size == 0:
        return 0.0, 1.0
    q1, q3 = np.percentile(v, [25.0, 75.0])
    iqr = q3 - q1
    a = max(float(v.min()), q1 - fence * iqr)
    b = min(float(v.max()), q3 + fence * iqr)
    pad = 0.02 * max(b - a, 1.0)
    return a - pad, b + pad


def plot_apsides(result, path) -> str:
    """Periapsis against apoapsis altitude of every bound sample: the central 99 % (left) and a
    zoom on the reach box, which is only 2 km wide in ra (right)."""
    import matplotlib.pyplot as plt

    rp, ra, ok = _apsides(result)
    ins = np.asarray(result.inserted)
    h_rp, h_ra = altitude_km(rp), altitude_km(ra)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    ra_c = float(result.target.ra_km) - R_EARTH_KM
    rp_floor = float(result.target.rp_min_km) - R_EARTH_KM
    views = ((axes[0], _central(h_ra), _central(h_rp), "central 99 % of the samples"),
             (axes[1], (ra_c - 5.0, ra_c + 5.0), (rp_floor - 40.0, ra_c + 5.0),
              "zoom on the reach box"))
    for ax, xlim, ylim, title in views:
        miss = ok & ~ins
        ax.scatter(h_ra[miss], h_rp[miss], s=1, color="tab:gray", alpha=0.4, rasterized=True,
                   label=f"missed ({int((~ins).sum()):,})")
        ax.scatter(h_ra[ins], h_rp[ins], s=3, color="tab:green", rasterized=True,
                   label=f"inserted ({int(ins.sum()):,})")
        _box(ax, result.target, label="reach: |ra − ra*| ≤ 1 km, rp ≥ 6477 km")
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_title(title)
        ax.set_xlabel("apoapsis altitude ra − R_E (km)")
        ax.set_ylabel("periapsis altitude rp − R_E (km)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle(f"dispersions: {result.n:,} samples, insertion {100 * result.probability:.2f} %"
                 f" (95 % interval {100 * result.interval[0]:.2f}–"
                 f"{100 * result.interval[1]:.2f} %)")
    return save(fig, path)


def plot_apsis_histograms(result, path) -> str:
    """Histograms of periapsis and apoapsis radius over the bulk of the samples (`_bulk`; the
    number left out is in the title) with the reach criterion's lines."""
    import matplotlib.pyplot as plt

    rp, ra, ok = _apsides(result)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    outside = []
    for ax, values, color, label in ((a1, rp, "tab:blue", "periapsis radius rp (km)"),
                                     (a2, ra, "tab:orange", "apoapsis radius ra (km)")):
        lo, hi = _bulk(np.where(ok, values, np.nan))
        inside = ok & (values >= lo) & (values <= hi)
        outside.append(int((ok & ~inside).sum()))
        ax.hist(values[inside], bins=120, range=(lo, hi), color=color)
        ax.set_xlim(lo, hi)
        ax.set_xlabel(label)
        ax.grid(True, alpha=0.3)
    a1.set_ylabel("samples")
    rp_min, tol = float(result.target.rp_min_km), float(result.target.ra_tol_km)
    a1.axvline(rp_min, color="k", ls="--", lw=1, label=f"rp ≥ {rp_min:g} km")
    ra_t = float(result.target.ra_km)
    for x in (ra_t - tol, ra_t + tol):
        a2.axvline(x, color="k", ls="--", lw=1)
    a2.plot([], [], color="k", ls="--", lw=1, label=f"ra* ± {tol:g} km "
            f"({ra_t:g} km)")
    a1.legend(fontsize=8)
    a2.legend(fontsize=8)
    unbound = int((~ok).sum())
    fig.suptitle(f"{result.n:,} samples; outside the ranges shown: {outside[0]:,} in rp, "
                 f"{outside[1]:,} in ra; {unbound:,} unbound or non-finite")
    return save(fig, path)


def plot_fan(flights, inserted, path, *, target=None) -> str:
    """Altitude against downrange of sampled flights (flown with n_save > 0), green where the
    sample was inserted."""
    traj = flights.trajectory.flat()
    x = np.asarray(traj.state.x_km)
    h = altitude_km(np.asarray(traj.state.r_km))
    fig, ax = new_figure(f"altitude against downrange, {x.shape[0]} samples",
                         "downrange x (km)", "altitude h (km)")
    for k in range(x.shape[0]):
        color = "tab:green" if inserted[k] else "tab:gray"
        ax.plot(x[k], h[k], color=color, lw=0.5, alpha=0.6)
    if target is not None:
        for r, style, name in ((target.ra_km, "--", "target apoapsis"),
                               (target.rp_km, ":", "target periapsis")):
            ax.axhline(float(r) - R_EARTH_KM, color="k", ls=style, lw=0.8,
                       label=f"{name} {float(r) - R_EARTH_KM:g} km")
    # A legend entry only for what is drawn: no "inserted" when no plotted sample is.
    n_in = int(np.sum(np.asarray(inserted[: x.shape[0]], dtype=bool)))
    for count, color, name in ((n_in, "tab:green", "inserted"),
                               (x.shape[0] - n_in, "tab:gray", "missed")):
        if count:
            ax.plot([], [], color=color, label=f"{name} ({count})")
    ax.set_ylim(bottom=0.0)
    ax.legend(fontsize=8)
    return save(fig, path)


def plot_guided_apsides(runs: dict, path, title: str | None = None) -> str:
    """Periapsis against apoapsis altitude of the samples of several Monte Carlo results of one
    target (runs: label → MonteCarloResult, e.g. unguided and guided), with the reach box: all
    of them (left) and a zoom on the box (right)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    colors = ("tab:gray", "tab:blue", "tab:orange", "tab:purple")
    target = next(iter(runs.values())).target
    ra_c = float(target.ra_km) - R_EARTH_KM
    rp_floor = float(target.rp_min_km) - R_EARTH_KM
    spans = []
    for (label, result), color in zip(runs.items(), colors, strict=False):
        rp, ra, ok = _apsides(result)
        h_rp, h_ra = altitude_km(rp), altitude_km(ra)
        spans.append((_central(h_ra), _central(h_rp)))
        for ax in axes:
            ax.scatter(h_ra[ok], h_rp[ok], s=1, color=color, alpha=0.35, rasterized=True,
                       label=f"{label}: {100 * result.probability:.2f} % inserted")
    lo_ra = min(s[0][0] for s in spans)
    hi_ra = max(s[0][1] for s in spans)
    lo_rp = min(s[1][0] for s in spans)
    hi_rp = max(s[1][1] for s in spans)
    views = ((axes[0], (lo_ra, hi_ra), (lo_rp, hi_rp), "central 99 % of each run"),
             (axes[1], (ra_c - 3.0, ra_c + 3.0), (rp_floor - 40.0, ra_c + 5.0),
              "zoom on the reach box"))
    for ax, xlim, ylim, name in views:
        _box(ax, target)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_title(name)
        ax.set_xlabel("apoapsis altitude ra − R_E (km)")
        ax.set_ylabel("periapsis altitude rp − R_E (km)")
        ax.grid(True, alpha=0.3)
    axes[1].legend(fontsize=8, loc="lower left", markerscale=6)
    if title:
        fig.suptitle(title)
    return save(fig, path)
