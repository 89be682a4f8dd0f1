"""The flight model written again with NumPy and scipy's DOP853, independent of JAX: the
per-flight baseline of the batched benchmarks."""

import numpy as np
from scipy.integrate import solve_ivp

import ascent_jax as aj


def scipy_flight(isp_s, mdot_kgs, coast_s, structure_kg=None, gamma0_deg=70.0,
                 density_scale=1.0, *, rtol=1e-8, t_final_s=555.0):
    """Final (x, r, V, γ, m) of one flight, phase by phase, with the exponential atmosphere."""
    veh = aj.Vehicle.from_shares(warn=False)
    mp = np.asarray(veh.propellant_kg)
    mc = np.asarray(veh.structure_kg) if structure_kg is None else np.asarray(structure_kg)
    mu, re, g0 = aj.MU_KM3_S2, aj.R_EARTH_KM, aj.G0_KMS2
    area, cd = float(veh.reference_area_m2) * 1e-6, float(veh.drag_coefficient)

    def rhs(t, y, thrust, mdot):
        _, r, v, gam, m = y
        g = mu / r**2
        rho = density_scale * 1.225e9 * np.exp(-max(r - re, -5.0) / 7.2)
        drag = 0.5 * rho * v * v * area * cd
        return [v * np.cos(gam), v * np.sin(gam), (thrust - drag) / m - g * np.sin(gam),
                (v / r - g / max(v, 1e-9)) * np.cos(gam), -mdot]

    def hit(t, y, *a):
        return y[1] - re + 1e-6
    hit.terminal = True

    m0 = float(mp.sum() + mc.sum() + float(veh.payload_kg))
    y = [0.0, re, 0.01, np.deg2rad(gamma0_deg), m0]
    phases = []
    for k in range(3):
        phases.append((mp[k] / mdot_kgs[k], mdot_kgs[k] * g0 * isp_s[k], mdot_kgs[k], mc[k]))
        if k < 2:
            phases.append((coast_s[k], 0.0, 0.0, 0.0))
    end = sum(p[0] for p in phases)
    phases.append((max(t_final_s - end, 0.0), 0.0, 0.0, 0.0))
    t = 0.0
    for dur, thrust, mdot, drop in phases:
        if dur > 0:
            sol = solve_ivp(rhs, (t, t + dur), y, method="DOP853", rtol=rtol, atol=rtol,
                            args=(thrust, mdot), events=hit)
            y = list(sol.y[:, -1])
            t = sol.t[-1]
            if sol.status == 1:
                return y
        y[4] -= drop
    return y
