"""Figures of grains designed to a thrust profile: thrust against the reference, the grains'
cross-sections, and the designed vehicle's trajectory against the reference."""

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle, Rectangle

from ._style import altitude_km, mark_target_altitudes, save

__all__ = ["plot_grain_sections", "plot_grain_thrust", "plot_trajectory_against_reference"]


def plot_grain_thrust(stages, path, *, title: str) -> str:
    """One panel per stage: the required thrust (kN) and the designed grain's, against time
    from the stage's ignition (s). `stages`: dicts with `t_ref_s`, `thrust_ref_kN`, `t_s`,
    `thrust_kN` and `label` (the fit's status and error)."""
    fig, axes = plt.subplots(1, len(stages), figsize=(4.2 * len(stages), 3.8),
                             constrained_layout=True, squeeze=False)
    for k, (ax, s) in enumerate(zip(axes[0], stages, strict=True), start=1):
        ax.plot(s["t_ref_s"], s["thrust_ref_kN"], color="0.3", ls="--", label="reference")
        ax.plot(s["t_s"], s["thrust_kN"], color=f"C{k - 1}", label="designed grain")
        ax.set_title(f"stage {k}: {s['label']}", fontsize=9)
        ax.set_xlabel("time from ignition (s)")
        ax.set_ylabel("thrust (kN)")
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    return save(fig, path)


def plot_grain_sections(grains, path, *, title: str) -> str:
    """Each stage's BATES segment: its end face (outer and core circles) and its side (one
    segment's length, and how many are stacked), in m. `grains`: dicts with `diameter_m`,
    `core_m`, `length_m`, `segments`, `throat_m`, `exit_m`."""
    fig, axes = plt.subplots(2, len(grains), figsize=(3.6 * len(grains), 6.0),
                             constrained_layout=True, squeeze=False)
    for k, g in enumerate(grains):
        face, side = axes[0, k], axes[1, k]
        r, rc = 0.5 * g["diameter_m"], 0.5 * g["core_m"]
        face.add_patch(Circle((0, 0), r, color="C1", alpha=0.6))
        face.add_patch(Circle((0, 0), rc, color="white"))
        face.add_patch(Circle((0, 0), 0.5 * g["throat_m"], fill=False, ls=":", color="k"))
        face.set_xlim(-1.1 * r, 1.1 * r)
        face.set_ylim(-1.1 * r, 1.1 * r)
        face.set_aspect("equal")
        face.set_title(f"stage {k + 1}: D {g['diameter_m']:.3g} m, core {g['core_m']:.3g} m\n"
                       f"throat {g['throat_m']:.3g} m (dotted), exit {g['exit_m']:.3g} m",
                       fontsize=8)
        face.set_xlabel("m")
        length = g["length_m"]
        side.add_patch(Rectangle((0, -r), length, 2 * r, color="C1", alpha=0.6))
        side.add_patch(Rectangle((0, -rc), length, 2 * rc, color="white"))
        side.set_xlim(-0.05 * length, 1.05 * length)
        side.set_ylim(-1.2 * r, 1.2 * r)
        side.set_title(f"one of {g['segments']} segments, {length:.3g} m long", fontsize=8)
        side.set_xlabel("m")
    fig.suptitle(title)
    return save(fig, path)


def plot_trajectory_against_reference(reference, flight, path, *, title: str) -> str:
    """Altitude (km) against downrange (km) of the 2PBVP reference and of a flight (flown with
    n_save > 0), with the target's apsis altitudes."""
    fig, ax = plt.subplots(figsize=(7.0, 4.5), constrained_layout=True)
    x_ref, h_ref = reference.altitude_vs_downrange()
    ax.plot(np.asarray(x_ref), np.asarray(h_ref), color="0.3", ls="--", label="reference")
    traj = flight.trajectory.flat()
    ax.plot(np.asarray(traj.state.x_km), altitude_km(np.asarray(traj.state.r_km)),
            label="designed grains")
    mark_target_altitudes(ax)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("downrange x (km)")
    ax.set_ylabel("altitude h (km)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return save(fig, path)
