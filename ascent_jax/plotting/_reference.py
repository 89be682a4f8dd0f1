"""Figures of the 2PBVP reference ascent (study Figs 6a–d, 8, 9) and the γ(0)–tf curve.

Units: time s, altitude and downrange km, speed km/s, u1 m/s², thrust kN, angles degrees.
"""

import numpy as np

from ._style import LEGEND, altitude_km, mark_target_altitudes, new_figure, save


def bvp_histories(traj, out, *, label: str) -> list[str]:
    """u1 (m/s²), γ (deg), v (km/s) and h (km) against time (s) (study Figs 6a–d) into the
    OutputFolder `out`, with the boundary values marked. `traj` is a BVPTrajectory; `label`
    names the mode (given tf, or the tf for a given γ(0))."""
    t = np.asarray(traj.t)
    panels = [  # file, symbol, unit, axis label, values, samples with a boundary value
        ("fig6a_u1.png", "u1", " m/s²", "net longitudinal acceleration u1 (m/s²)",
         np.asarray(traj.u1) * 1e3, ()),
        ("fig6b_gamma.png", "γ", "°", "flight-path angle γ (deg)",
         np.rad2deg(np.asarray(traj.gamma)), (0, -1)),
        ("fig6c_v.png", "v", " km/s", "speed v (km/s)", np.asarray(traj.v), (0, -1)),
        ("fig6d_h.png", "h", " km", "altitude h (km)", altitude_km(np.asarray(traj.r)),
         (0, -1)),
    ]
    paths = []
    for name, short, unit, ylabel, y, ends in panels:
        fig, ax = new_figure(f"Reference 2PBVP: {ylabel.split(' (')[0]} ({label})",
                             "time t (s)", ylabel)
        ax.plot(t, y, label=ylabel.split(" (")[0])
        if short == "u1":
            ax.axhline(0.0, color="k", lw=0.8, ls=":", label="u1 = 0 (below: braking)")
        for i in ends:
            free = short == "γ" and i == 0  # γ(0) is free: the 2PBVP's answer
            value = 0.0 if abs(y[i]) < 1e-9 else float(y[i])
            where = "0" if i == 0 else "tf"
            ax.plot(t[i], y[i], "D" if free else "o", color="tab:red" if free else "k",
                    label=f"{short}({where}) = {value:.4g}{unit} "
                          + ("(free: the 2PBVP's result)" if free else "(boundary condition)"))
        ax.legend(**LEGEND)
        with out.open(name) as fh:
            save(fig, fh)
        paths.append(name)
    return paths


def _at_burnouts(flight, *values):
    t = np.asarray(flight.t_s)
    bo = [b for b in np.asarray(flight.burnout_t_s, dtype=float) if np.isfinite(b)]
    return bo, [np.interp(bo, t, np.asarray(v)) for v in values]


def reference_trajectory(flight, path) -> str:
    """Altitude (km) against downrange (km) of the reference flight (study Fig 8), with its
    burnouts and the target's apsis altitudes."""
    x, h = (np.asarray(a) for a in flight.altitude_vs_downrange())
    fig, ax = new_figure("Reference trajectory (the reference flight of the 2PBVP control)",
                         "downrange x (km)", "altitude h (km)")
    ax.plot(x, h, label="reference flight")
    bo, (xb, hb) = _at_burnouts(flight, x, h)
    for n, (tb, xi, hi) in enumerate(zip(bo, xb, hb, strict=True), start=1):
        ax.plot(xi, hi, "o", color="tab:red", ms=5, label="stage burnouts" if n == 1 else None)
        ax.annotate(f"stage {n} burnout, t = {tb:.1f} s", (xi, hi), textcoords="offset points",
                    xytext=(6, -14), fontsize=8)
    mark_target_altitudes(ax)
    ax.set_ylim(bottom=0.0)
    ax.legend(loc="lower right", **LEGEND)
    return save(fig, path)


def reference_thrust(flight, path) -> str:
    """Reference thrust T_ref = m u1* + D (kN) against time (s), per stage (study Fig 9)."""
    t, thrust, stage = (np.asarray(a) for a in (flight.t_s, flight.thrust_kN, flight.stage))
    fig, ax = new_figure("Reference thrust profile T_ref = m u1* + D", "time t (s)",
                         "thrust T_ref (kN)")
    for n in (1, 2, 3, 4):
        sel = stage == n
        if sel.any():
            ax.plot(t[sel], thrust[sel], label=f"stage {n}" if n < 4 else
                    "after the propellant is exhausted")
    for k, tb in enumerate(_at_burnouts(flight)[0]):
        ax.axvline(tb, color="k", lw=0.6, ls=":", label="burnouts" if k == 0 else None)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.legend(**LEGEND)
    return save(fig, path)


def _crossing(tf, g0, target):
    """tf (s) where the piecewise-linear γ(0)(tf) first crosses `target` (deg), or None."""
    ok = np.isfinite(g0)
    tf, g0 = tf[ok], g0[ok]
    for k in range(tf.size - 1):
        a, b = g0[k] - target, g0[k + 1] - target
        if a == 0.0 or a * b < 0.0:
            return float(tf[k] + (tf[k + 1] - tf[k]) * a / (a - b))
    return None


def gamma0_vs_tf(tf_s, gamma0_deg, path, *, target_deg: float | None = None,
                 crossing_tf_s: float | None = None, used=None, study=None) -> str:
    """The optimal launch angle γ(0) (deg) against the final time tf (s).

    target_deg: a launch angle to mark, with the tf where the curve crosses it
        (`crossing_tf_s` if given, e.g. from `solve_reference_for_gamma0`, else interpolated).
    used: (tf_s, γ0_deg) of the solution a run used; study: (tf_s, γ0_deg) the study states."""
    tf, g0 = np.asarray(tf_s, dtype=float), np.asarray(gamma0_deg, dtype=float)
    fig, ax = new_figure("Optimal launch angle γ(0) against the final time tf (2PBVP)",
                         "final time tf (s)", "optimal launch angle γ(0) (deg)")
    ax.plot(tf, g0, "o-", ms=4, label="2PBVP solutions")
    if target_deg is not None:
        ax.axhline(target_deg, color="k", ls="--", lw=0.8, label=f"γ(0) = {target_deg:g}°")
        tc = crossing_tf_s if crossing_tf_s is not None else _crossing(tf, g0, target_deg)
        if tc is not None:
            ax.axvline(tc, color="tab:green", ls=":", lw=1.0)
            ax.plot(tc, target_deg, "o", color="tab:green", ms=9, mfc="none", mew=2,
                    label=f"γ(0) = {target_deg:g}° at tf = {tc:.1f} s")
    if used is not None:
        ax.plot(*used, "*", color="tab:blue", ms=14, mec="k", mew=0.5,
                label=f"this run: tf = {used[0]:g} s, γ(0) = {used[1]:.2f}°")
    if study is not None:
        ax.plot(*study, "X", color="tab:red", ms=10, mec="k", mew=0.5,
                label=f"the study's statement: tf = {study[0]:g} s, γ(0) = {study[1]:g}°")
    ax.legend(loc="lower right", **LEGEND)
    return save(fig, path)
