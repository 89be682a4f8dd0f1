"""Ground tracks: latitude against longitude of flights on the turning Earth."""

import numpy as np

from ._style import LEGEND, new_figure, save


def _unwrap_deg(lon_rad):
    """Longitude in degrees, unwrapped along each track so a crossing of ±180° is no jump."""
    return np.rad2deg(np.unwrap(np.asarray(lon_rad, dtype=float), axis=-1))


def plot_ground_track(flights, path, *, inserted=None, site=None, title=None) -> str:
    """Latitude against longitude of one flight or a batch (flown with n_save > 0), the launch
    site marked; with `inserted`, green where a sample was inserted."""
    traj = flights.trajectory.flat()
    lat = np.rad2deg(np.asarray(traj.state.latitude_rad, dtype=float))
    lon = _unwrap_deg(traj.state.longitude_rad)
    lat, lon = np.atleast_2d(lat), np.atleast_2d(lon)
    n = lat.shape[0]
    fig, ax = new_figure(title or (f"ground track, {n} flights" if n > 1 else "ground track"),
                         "longitude (deg, east positive)", "latitude (deg)")
    for k in range(n):
        if inserted is None:
            color = "tab:blue"
        else:
            color = "tab:green" if inserted[k] else "tab:gray"
        ax.plot(lon[k], lat[k], color=color, lw=0.8 if n == 1 else 0.5,
                alpha=1.0 if n == 1 else 0.6)
        ax.plot(lon[k, -1], lat[k, -1], "o", color=color, ms=3 if n == 1 else 1.5)
    if site is not None:
        ax.plot(site[1], site[0], "k^", ms=7, label=f"launch site ({site[0]:g}°, {site[1]:g}°)")
    if inserted is not None:
        ax.plot([], [], color="tab:green", label="inserted")
        ax.plot([], [], color="tab:gray", label="missed")
    ax.plot([], [], "o", color="k", ms=3, label="end of the flight")
    # Degrees of latitude and longitude at one scale (a map), with room around the tracks.
    span = max(np.ptp(lat), np.ptp(lon), 1.0)
    centre = 0.5 * (np.min(lat) + np.max(lat))
    ax.set_ylim(centre - 0.3 * span - 0.5, centre + 0.3 * span + 0.5)
    ax.set_xlim(np.min(lon) - 0.05 * span, np.max(lon) + 0.05 * span)
    ax.legend(**LEGEND)
    return save(fig, path)
