"""The 3-D flight over a turning Earth written again with NumPy and scipy's DOP853, from the
equations in docs/model.md ("Launch site and the rotating Earth"), independent of the package's
code: inertial Cartesian state, thrust and drag along v − ω×r, gravity μr/|r|³, the exponential
atmosphere, the six phases with structure drops and a ground impact at 1 mm below R_E. A stage
may burn a motor table instead of a constant thrust: thrust and mass flow linear between knots,
or for a cubic table the Hermite cubic in its textbook basis through the knots' values and rates
(each knot interval integrated on its own), less the pressure thrust p_a A_e × factor at the
isothermal ambient pressure 101,325 Pa · exp(−h/7.2), clamped at zero."""

import numpy as np
from scipy.integrate import solve_ivp

MU, RE, G0 = 398600.4418, 6378.14, 9.80665e-3


def site_state(lat_deg, lon_deg, az_deg, v0, gamma0_deg, omega, r0=RE):
    """Inertial (r⃗, v⃗) at t = 0 of a launch at (φ, λ) on heading `az` with ground speed v0
    at angle γ0."""
    p, l, a, g = np.deg2rad([lat_deg, lon_deg, az_deg, gamma0_deg])
    up = np.array([np.cos(p) * np.cos(l), np.cos(p) * np.sin(l), np.sin(p)])
    east = np.array([-np.sin(l), np.cos(l), 0.0])
    north = np.array([-np.sin(p) * np.cos(l), -np.sin(p) * np.sin(l), np.cos(p)])
    v_rel = v0 * (np.cos(g) * (np.cos(a) * north + np.sin(a) * east) + np.sin(g) * up)
    r = r0 * up
    return r, v_rel + np.cross([0.0, 0.0, omega], r)


def fly_site(isp_s, mdot_kgs, coast_s, propellant_kg, structure_kg, payload_kg, *,
             lat_deg, lon_deg, az_deg, omega, v0=0.01, gamma0_deg=70.0, t_final=555.0,
             area_m2=np.pi * 0.55**2 / 4, cd=0.5, rtol=1e-12, steering=None, loads=None,
             tables=None):
    """(t_end, r⃗, v⃗, m, status) at the end of the flight. steering: (t_s, angle_deg) knots of
    δ(t), the thrust turned from v_rel toward the local vertical in the plane of r and v_rel.
    loads: a list that receives (t, q kPa, axial g0) on a dense grid of every phase.
    tables: None, or per stage None or a dict of NumPy arrays t_s, thrust_N, mdot_kgs,
    pressure_factor (and for a cubic table thrust_rate, mdot_rate, factor_rate with cubic = 1)
    and numbers exit_area_m2, propellant_kg: that stage burns the table (its
    propellant replaces propellant_kg[k]; what the table leaves unburnt goes with the
    structure)."""
    w = np.array([0.0, 0.0, omega])
    area = area_m2 * 1e-6

    def delta(t):
        return 0.0 if steering is None else np.deg2rad(np.interp(t, *steering))

    def thrust_dir(r, u, t):
        uh = u / max(np.linalg.norm(u), 1e-9)
        normal = r / np.linalg.norm(r) - np.dot(r / np.linalg.norm(r), uh) * uh
        normal = normal / max(np.linalg.norm(normal), 1e-12)
        d = delta(t)
        return np.cos(d) * uh + np.sin(d) * normal, np.cos(d)

    def rhs(t, y, thrust, mdot):
        r, v, m = y[0:3], y[3:6], y[6]
        rn = np.linalg.norm(r)
        if callable(thrust):
            thrust, mdot = thrust(t, rn - RE)
        u = v - np.cross(w, r)
        un = np.linalg.norm(u)
        rho = 1.225e9 * np.exp(-max(rn - RE, -5.0) / 7.2)
        drag = 0.5 * rho * un * un * area * cd
        direction, _ = thrust_dir(r, u, t)
        acc = (thrust * direction - drag * u / max(un, 1e-9)) / m - MU * r / rn**3
        return np.concatenate([v, acc, [-mdot]])

    def record(sol, t0, t1, thrust):
        # A table's knot interval is short: 401 points resolve it as finely as 20,001 a burn.
        ts = np.linspace(t0, t1, 401 if callable(thrust) else 20001)
        for t, y in zip(ts, sol.sol(ts).T, strict=True):
            r, v, m = y[0:3], y[3:6], y[6]
            u = v - np.cross(w, r)
            un = np.linalg.norm(u)
            rho = 1.225 * np.exp(-(np.linalg.norm(r) - RE) / 7.2)
            q = 0.5e3 * rho * un * un
            _, c = thrust_dir(r, u, t)
            push = thrust(t, np.linalg.norm(r) - RE)[0] if callable(thrust) else thrust
            loads.append((t, q, (push * c - q * area_m2 * cd) / m / G0))

    def hit(t, y, *a):
        return np.linalg.norm(y[0:3]) - RE + 1e-6
    hit.terminal = True

    tables = [None] * 3 if tables is None else list(tables)
    propellant_kg = [m if tab is None else tab["propellant_kg"]
                     for m, tab in zip(propellant_kg, tables, strict=True)]
    r0, v0_vec = site_state(lat_deg, lon_deg, az_deg, v0, gamma0_deg, omega)
    y = np.concatenate([r0, v0_vec, [np.sum(propellant_kg) + np.sum(structure_kg) + payload_kg]])
    phases = []
    for k in range(3):
        tab = tables[k]
        if tab is None:
            phases.append((propellant_kg[k] / mdot_kgs[k], mdot_kgs[k] * G0 * isp_s[k],
                           mdot_kgs[k], structure_kg[k], None))
        else:
            # Simpson's rule: exact for a line and for a cubic.
            ts = tab["t_s"]
            burnt = sum((ts[i + 1] - ts[i]) / 6.0 * (_piece(tab, "mdot_kgs", i, 0.0)
                                                     + 4.0 * _piece(tab, "mdot_kgs", i, 0.5)
                                                     + _piece(tab, "mdot_kgs", i, 1.0))
                        for i in range(len(ts) - 1))
            phases.append((ts[-1], None, None, structure_kg[k] + propellant_kg[k] - burnt, tab))
        if k < 2:
            phases.append((coast_s[k], 0.0, 0.0, 0.0, None))
    end = sum(p[0] for p in phases)
    phases.append((max(t_final - end, 0.0), 0.0, 0.0, 0.0, None))
    t = 0.0
    for dur, thrust, mdot, drop, tab in phases:
        pieces = [(t, t + dur, thrust, mdot)] if tab is None else _table_pieces(tab, t)
        for a, b, f, md in pieces:
            if b <= a:
                continue
            sol = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=rtol, atol=rtol,
                            args=(f, md), events=hit, dense_output=loads is not None)
            if loads is not None:
                record(sol, a, sol.t[-1], f)
            y, t = sol.y[:, -1].copy(), sol.t[-1]
            if sol.status == 1:
                return t, y[0:3], y[3:6], y[6], "impact"
        y[6] -= drop
    return t, y[0:3], y[3:6], y[6], "ok"


_RATES = {"thrust_N": "thrust_rate", "mdot_kgs": "mdot_rate", "pressure_factor": "factor_rate"}


def _piece(tab, key, i, frac):
    """Field `key` of the table in knot interval i at fraction `frac` of it: the line between
    the knots, or with tab["cubic"] the cubic Hermite through their values and rates."""
    v0, v1 = tab[key][i], tab[key][i + 1]
    if not tab.get("cubic", 0.0):
        return v0 + frac * (v1 - v0)
    h = tab["t_s"][i + 1] - tab["t_s"][i]
    d0, d1 = h * tab[_RATES[key]][i], h * tab[_RATES[key]][i + 1]
    x = frac
    return ((2 * x**3 - 3 * x**2 + 1) * v0 + (x**3 - 2 * x**2 + x) * d0
            + (-2 * x**3 + 3 * x**2) * v1 + (x**3 - x**2) * d1)


def _table_pieces(tab, t0):
    """One (start, end, thrust(t, h), None) per knot interval of a table ignited at t0: the
    thrust function returns (thrust kN, mass flow kg/s), `_piece` inside its interval."""
    ts = tab["t_s"]
    pieces = []
    for i in range(len(ts) - 1):
        def f(t, h, i=i):
            frac = (t - t0 - ts[i]) / (ts[i + 1] - ts[i])
            lin = {k: _piece(tab, k, i, frac) for k in _RATES}
            p_amb = 101325.0 * np.exp(-max(h, -5.0) / 7.2)
            thrust = max(lin["thrust_N"] - p_amb * tab["exit_area_m2"] * lin["pressure_factor"],
                         0.0)
            return 1e-3 * thrust, lin["mdot_kgs"]
        pieces.append((t0 + ts[i], t0 + ts[i + 1], f, None))
    return pieces


def describe(t, r, v, omega):
    """(r, V, γ, latitude, Earth-fixed longitude, inclination), km, km/s, rad."""
    rn, vn = np.linalg.norm(r), np.linalg.norm(v)
    gamma = np.arcsin(np.dot(r, v) / (rn * vn))
    lat = np.arcsin(r[2] / rn)
    lon = np.arctan2(r[1], r[0]) - omega * t
    lon = (lon + np.pi) % (2 * np.pi) - np.pi
    h = np.cross(r, v)
    return rn, vn, gamma, lat, lon, np.arccos(h[2] / np.linalg.norm(h))
