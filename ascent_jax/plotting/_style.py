"""Shared figure conventions. Plotting imports physics; physics never imports plotting."""

import matplotlib

matplotlib.use("Agg")  # files, not windows: the users run sweeps headless

import matplotlib.pyplot as plt  # noqa: E402

from .._constants import R_EARTH_KM  # noqa: E402

TARGET_PERIGEE_ALT_KM = 100.0
TARGET_APOGEE_ALT_KM = 200.0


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
    return r_km - R_EARTH_KM
