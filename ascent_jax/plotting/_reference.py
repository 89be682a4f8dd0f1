"""Figures of the 2PBVP reference ascent (study Figs 6a–d, 8, 9) and the γ(0)–tf curve."""

import numpy as np

from ._style import altitude_km, new_figure, save


def bvp_histories(traj, out, *, label: str) -> list[str]:
    """u1, γ, v and h against time (study Figs 6a–d) into the OutputFolder `out`.
    `traj` is a BVPTrajectory."""
    t = np.asarray(traj.t)
    panels = [
        ("fig6a_u1.png", "u1 (m/s²)", np.asarray(traj.u1) * 1e3),
        ("fig6b_gamma.png", "flight-path angle γ (deg)", np.rad2deg(np.asarray(traj.gamma))),
        ("fig6c_v.png", "speed v (km/s)", np.asarray(traj.v)),
        ("fig6d_h.png", "altitude h (km)", altitude_km(np.asarray(traj.r))),
    ]
    paths = []
    for name, ylabel, y in panels:
        fig, ax = new_figure(f"Reference 2PBVP: {ylabel.split(' (')[0]} ({label})", "time (s)",
                             ylabel)
        ax.plot(t, y)
        with out.open(name) as fh:
            save(fig, fh)
        paths.append(name)
    return paths


def reference_trajectory(flight, path) -> str:
    """Altitude against downrange of the reference flight (study Fig 8)."""
    x, h = (np.asarray(a) for a in flight.altitude_vs_downrange())
    fig, ax = new_figure("Reference trajectory", "downrange (km)", "altitude (km)")
    ax.plot(x, h)
    return save(fig, path)


def reference_thrust(flight, path) -> str:
    """Reference thrust T_ref = m u1* + D against time, per stage (study Fig 9)."""
    t, thrust, stage = (np.asarray(a) for a in (flight.t_s, flight.thrust_kN, flight.stage))
    fig, ax = new_figure("Reference thrust profile", "time (s)", "thrust (kN)")
    for n in (1, 2, 3, 4):
        sel = stage == n
        if sel.any():
            ax.plot(t[sel], thrust[sel], label=f"stage {n}" if n < 4 else "propellant exhausted")
    ax.legend()
    return save(fig, path)


def gamma0_vs_tf(tf_s, gamma0_deg, path, *, target_deg: float | None = None) -> str:
    """The optimal launch angle γ(0) against the final time tf."""
    fig, ax = new_figure("Optimal launch angle against final time", "tf (s)", "γ(0) (deg)")
    ax.plot(np.asarray(tf_s), np.asarray(gamma0_deg), "o-")
    if target_deg is not None:
        ax.axhline(target_deg, color="k", ls="--", lw=0.8, label=f"γ(0) = {target_deg:g}°")
        ax.legend()
    return save(fig, path)
