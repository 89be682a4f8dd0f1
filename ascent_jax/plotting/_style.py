"""Shared figure conventions. Plotting imports physics; physics never imports plotting.

Units everywhere: time s, distance and altitude km, speed km/s, thrust kN, angles degrees.
"""

import matplotlib

matplotlib.use("Agg")  # files, not windows: the users run sweeps headless

import matplotlib.pyplot as plt  # noqa: E402

from ..model import R_EARTH_KM, TARGET  # noqa: E402

TARGET_PERIGEE_ALT_KM = float(TARGET.rp_km) - R_EARTH_KM
TARGET_APOGEE_ALT_KM = float(TARGET.ra_km) - R_EARTH_KM
LEGEND = dict(fontsize=8, framealpha=0.85)
"""Keyword arguments of every legend: small, on a nearly opaque box."""


def new_figure(title: str, xlabel: str, ylabel: str, *, figsize=(7.0, 4.5)):
    """A figure with one labelled axis (labels carry units)."""
    fig, ax = plt.subplots(figsize=figsize, constrained_layout=True)
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return fig, ax


def save(fig, path) -> str:
    """Write `fig` to `path` (a file name or a binary file object; PNG at 150 dpi) and close
    it; returns the file's name."""
    fig.savefig(path, dpi=150, format="png")
    plt.close(fig)
    return str(getattr(path, "name", path))


def altitude_km(r_km):
    """Altitude above the spherical Earth, km, from the radius r, km."""
    return r_km - R_EARTH_KM


def mark_earth_radius(ax, **kw) -> None:
    """A labelled horizontal line at R_E (for axes of radius in km): a periapsis below it means
    the conic meets the Earth."""
    ax.axhline(R_EARTH_KM, color="tab:brown", lw=1.0, ls="-.",
               label=f"R_E = {R_EARTH_KM:g} km (Earth's surface)", **kw)


def mark_target_altitudes(ax) -> None:
    """Labelled horizontal lines at the target orbit's apsis altitudes (km): injection at the
    apoapsis sits on the upper one."""
    ax.axhline(TARGET_APOGEE_ALT_KM, color="k", ls="--", lw=0.8,
               label=f"target apoapsis {TARGET_APOGEE_ALT_KM:g} km")
    ax.axhline(TARGET_PERIGEE_ALT_KM, color="k", ls=":", lw=0.8,
               label=f"target periapsis {TARGET_PERIGEE_ALT_KM:g} km")


def colours() -> list[str]:
    """The colour cycle, for pairing lines across panels."""
    return plt.rcParams["axes.prop_cycle"].by_key()["color"]
