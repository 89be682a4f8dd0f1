"""An independent reference for the ascent of a multi-stage launch vehicle, in plain NumPy and
scipy (DOP853), written from the equations alone -- no JAX and no import of ascent_jax.

Units: km, s, kg, kN (so 1 kN / 1 kg = 1 km/s^2). Inertial frame: origin at the Earth's centre,
+z through the north pole, +x through latitude 0 / longitude 0 at t = 0; the Earth turns about
+z at omega. State y = (rx, ry, rz, vx, vy, vz, m):

    r' = v
    v' = -mu r/|r|^3 + (T/m) u - (1/m) 0.5 rho(h) 1e9 |v_rel| v_rel (S_m2 1e-6) CD
    m' = -mdot

with v_rel = v - (0, 0, omega) x r, h = |r| - R and rho(h) = rho0 exp(-h/H).

Vehicle: stages bottom first; each has a constant thrust and mass flow, a cutoff (None for
burnout, or a free cutoff in seconds after its ignition), a coast before its ignition (stage 1:
0) and booster groups that ignite `ignition_s` after their stage and drop their structure at
their burnout. Every ignition, booster burnout and stage end is an event; the phases are the
intervals between consecutive distinct event times (coasts included, zero-length intervals
not), and the drops happen between phases. The steering is either "gravity_turn" (thrust along
v_rel) or per-phase pitch/heading knots, uniform in each phase's normalised time and linearly
interpolated; the integration restarts at every phase boundary and every knot.

Public functions:
    phases(spec) -> list[dict]
    initial_state(spec) -> np.ndarray (7,)
    fly(spec, *, attitude, rtol=1e-12, atol=None, loads=False) -> dict
    pitch_program(spec, K, *, pitch_start_deg=89.0, pitch_end_deg=0.0, heading_deg=90.0)
    two_stage(), four_stage(), core_with_boosters(*, v0_kms=0.0, gamma0_deg=90.0)
    coast_only()   (vacuum, no thrust, no rotation: the energy-conservation check)
"""

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

EVENT_TOL_S = 1e-9  # event times closer than this are one event


# ----------------------------------------------------------------------------- timeline

def _merge_times(times):
    """Sorted distinct event times: times closer than EVENT_TOL_S (to the first of their
    cluster) are merged into that first one."""
    out = []
    for t in sorted(times):
        if not out or t - out[-1] > EVENT_TOL_S:
            out.append(float(t))
    return out


def _close(a, b):
    return abs(a - b) <= EVENT_TOL_S


def _engines(spec):
    """Every engine (stage core or booster group) as a dict: ignition, end, thrust, mdot,
    drop at end, stage (1-based), is_stage. Also the stage ignitions."""
    stages = spec["stages"]
    n = len(stages)
    if not 1 <= n <= 6:
        raise ValueError(f"1 to 6 stages, got {n}")
    engines, ignitions = [], []
    t = 0.0
    for k, st in enumerate(stages, start=1):
        coast = float(st.get("coast_before_s", 0.0))
        if k == 1 and coast != 0.0:
            raise ValueError("stage 1 has no coast before it")
        if coast < 0.0:
            raise ValueError("negative coast")
        ign = t + coast
        curve = st.get("curve")
        if curve is not None:
            # A thrust curve: thrust and mass flow linear between knots from the ignition;
            # it burns to its last knot, and what it burns is the trapezoid of its flow.
            ct = np.asarray(curve["t_s"], dtype=float)
            burnt = float(np.trapezoid(curve["mdot_kgs"], ct))
            prop, mdot = float(st["propellant_kg"]), burnt / float(ct[-1])
        else:
            prop, mdot = float(st["propellant_kg"]), float(st["mdot_kgs"])
        burnout = prop / mdot if mdot > 0.0 else math.inf
        if curve is not None:
            burnout = float(ct[-1])
        cut = st.get("cutoff")
        if cut is None or cut == "burnout":
            if not math.isfinite(burnout):
                raise ValueError(f"stage {k}: no mass flow and no cutoff")
            dur, unburnt = burnout, (prop - burnt if curve is not None else 0.0)
        else:
            dur = float(cut)
            if not 0.0 < dur <= burnout * (1.0 + 1e-15) + 1e-12:
                raise ValueError(f"stage {k}: cutoff {dur} s is not in (0, burnout {burnout} s]")
            unburnt = prop - mdot * dur
        end = ign + dur
        drop = float(st["structure_kg"]) + unburnt if k < n else 0.0
        engines.append(dict(ign=ign, end=end, thrust=0.0 if curve else float(st["thrust_kN"]),
                            mdot=0.0 if curve else mdot, drop=drop, stage=k, is_stage=True,
                            curve=curve))
        for b in st.get("boosters", []):
            c = int(b["count"])
            b_ign = ign + float(b["ignition_s"])
            b_end = b_ign + float(b["propellant_kg"]) / float(b["mdot_kgs"])
            if b_end > end + EVENT_TOL_S or b_ign < ign - EVENT_TOL_S:
                raise ValueError(f"stage {k}: a booster group burns outside its stage")
            engines.append(dict(ign=b_ign, end=b_end, thrust=c * float(b["thrust_kN"]),
                                mdot=c * float(b["mdot_kgs"]),
                                drop=c * float(b["structure_kg"]), stage=k, is_stage=False))
        ignitions.append(ign)
        t = end
    return engines, ignitions


def phases(spec):
    """The phase table, from the spec only: a list of dicts with t0_s, t1_s, thrust_kN,
    mdot_kgs, drop_kg (mass dropped at the phase's end), stage (1-based: the stage whose
    ignition the phase follows) and kind ("burn" or "coast")."""
    engines, ignitions = _engines(spec)
    times = [e["ign"] for e in engines] + [e["end"] for e in engines]
    times = _merge_times(times)
    table = []
    for a, b in zip(times[:-1], times[1:], strict=False):
        on = [e for e in engines if e["ign"] <= a + EVENT_TOL_S and e["end"] >= b - EVENT_TOL_S]
        thrust = sum(e["thrust"] for e in on)
        mdot = sum(e["mdot"] for e in on)
        drop = sum(e["drop"] for e in engines if _close(e["end"], b))
        stage = max(k for k, t in enumerate(ignitions, start=1) if t <= a + EVENT_TOL_S)
        kind = "burn" if on else "coast"
        curves = [(e["ign"], e["curve"]) for e in on if e.get("curve") is not None]
        table.append(dict(t0_s=a, t1_s=b, thrust_kN=thrust, mdot_kgs=mdot, drop_kg=drop,
                          stage=stage, kind=kind, curve=curves[0] if curves else None))
    return table


def initial_mass(spec):
    m = float(spec["payload_kg"])
    for st in spec["stages"]:
        m += float(st["propellant_kg"]) + float(st["structure_kg"])
        for b in st.get("boosters", []):
            m += int(b["count"]) * (float(b["propellant_kg"]) + float(b["structure_kg"]))
    return m


# ----------------------------------------------------------------------------- geometry

def _basis(phi, lam):
    cp, sp, cl, sl = math.cos(phi), math.sin(phi), math.cos(lam), math.sin(lam)
    up = (cp * cl, cp * sl, sp)
    east = (-sl, cl, 0.0)
    north = (-sp * cl, -sp * sl, cp)
    return up, east, north


def initial_state(spec):
    """y0 = (r0, v0, m0): r0 = R0 up0 (R0 = site r0_km, default the planet radius),
    v0 = omega x r0 + V0 (cos g0 (cos az north0 + sin az east0) + sin g0 up0)."""
    pl, site = spec["planet"], spec["site"]
    phi, lam, az, g0 = (math.radians(float(site[k])) for k in
                        ("latitude_deg", "longitude_deg", "azimuth_deg", "gamma0_deg"))
    r0 = float(site.get("r0_km", pl["radius_km"]))
    V0 = float(site["v0_kms"])
    w = float(pl["rotation_rad_s"])
    up, east, north = _basis(phi, lam)
    r = [r0 * c for c in up]
    hor = [math.cos(az) * n + math.sin(az) * e for n, e in zip(north, east, strict=False)]
    vrel = [V0 * (math.cos(g0) * h + math.sin(g0) * u) for h, u in zip(hor, up, strict=False)]
    v = [vrel[0] - w * r[1], vrel[1] + w * r[0], vrel[2]]
    return np.array(r + v + [initial_mass(spec)])


# ----------------------------------------------------------------------------- dynamics

def _make_rhs(spec, thrust, mdot, direction, curve=None):
    """direction(t, r, v_rel) -> unit thrust vector (3-tuple). curve: None or (ignition time,
    {"t_s", "thrust_kN", "mdot_kgs"}), added to the constant thrust and flow."""
    pl = spec["planet"]
    mu, R, w = float(pl["mu_km3_s2"]), float(pl["radius_km"]), float(pl["rotation_rad_s"])
    rho0, H = float(pl["rho0_kgm3"]), float(pl["scale_height_km"])
    k_drag = 0.5 * 1e9 * float(spec["reference_area_m2"]) * 1e-6 * float(spec["drag_coefficient"])

    def rhs(t, y):
        rx, ry, rz, vx, vy, vz, m = y.tolist()
        f, q = thrust, mdot
        if curve is not None:
            ign, c = curve
            f = f + float(np.interp(t - ign, c["t_s"], c["thrust_kN"], left=0.0, right=0.0))
            q = q + float(np.interp(t - ign, c["t_s"], c["mdot_kgs"], left=0.0, right=0.0))
        r = math.sqrt(rx * rx + ry * ry + rz * rz)
        g = -mu / (r * r * r)
        ax, ay, az = g * rx, g * ry, g * rz
        wx, wy, wz = vx + w * ry, vy - w * rx, vz  # v - (0,0,w) x r
        vr = math.sqrt(wx * wx + wy * wy + wz * wz)
        if rho0 != 0.0:
            d = k_drag * rho0 * math.exp(-(r - R) / H) * vr / m
            ax -= d * wx
            ay -= d * wy
            az -= d * wz
        if f != 0.0:
            ux, uy, uz = direction(t, (rx, ry, rz), (wx, wy, wz), vr)
            a = f / m
            ax += a * ux
            ay += a * uy
            az += a * uz
        return np.array([vx, vy, vz, ax, ay, az, -q])

    return rhs


G0_KMS2 = 9.80665e-3


def _make_loads(spec, thrust, direction, curve=None):
    """(t, y) -> (q kPa, axial acceleration in g0): q = 0.5 rho V_rel^2 and the sensed
    acceleration along the air-relative velocity, (T u.v_rel/V_rel - D)/m."""
    pl = spec["planet"]
    R, w = float(pl["radius_km"]), float(pl["rotation_rad_s"])
    rho0, H = float(pl["rho0_kgm3"]), float(pl["scale_height_km"])
    area, cd = float(spec["reference_area_m2"]), float(spec["drag_coefficient"])

    def loads(t, y):
        rx, ry, rz, vx, vy, vz, m = (float(x) for x in y)
        f = thrust
        if curve is not None:
            ign, c = curve
            f = f + float(np.interp(t - ign, c["t_s"], c["thrust_kN"], left=0.0, right=0.0))
        r = math.sqrt(rx * rx + ry * ry + rz * rz)
        wx, wy, wz = vx + w * ry, vy - w * rx, vz
        vr = math.sqrt(wx * wx + wy * wy + wz * wz)
        rho = rho0 * math.exp(-(r - R) / H)  # kg/m^3
        q_kpa = 0.5 * rho * vr * vr * 1e3  # (km/s)^2 = 1e6 (m/s)^2; Pa -> kPa
        drag_kn = q_kpa * area * cd  # kPa m^2 = kN
        along = 0.0
        if f != 0.0 and vr > 0.0:
            ux, uy, uz = direction(t, (rx, ry, rz), (wx, wy, wz), vr)
            along = f * (ux * wx + uy * wy + uz * wz) / vr
        elif vr == 0.0:
            along = f  # at rest in the air (on the pad) the whole thrust counts
        return q_kpa, (along - drag_kn) / m / G0_KMS2

    return loads


def _gravity_turn(t, r, vrel, vr):
    if vr == 0.0:
        raise ValueError("gravity turn with zero air-relative speed (give the site v0_kms > 0)")
    return vrel[0] / vr, vrel[1] / vr, vrel[2] / vr


def _pitch_heading(ta, tb, pa, pb, ha, hb):
    """Thrust direction with pitch and heading (degrees) linear in t from (ta: pa, ha) to
    (tb: pb, hb), in the local basis at the current position."""
    pa, pb, ha, hb = (math.radians(x) for x in (pa, pb, ha, hb))
    span = tb - ta

    def direction(t, r, vrel, vr):
        s = (t - ta) / span
        th = pa + (pb - pa) * s
        ps = ha + (hb - ha) * s
        phi = math.atan2(r[2], math.hypot(r[0], r[1]))
        lam = math.atan2(r[1], r[0])
        up, east, north = _basis(phi, lam)
        ct, st, cs, ss = math.cos(th), math.sin(th), math.cos(ps), math.sin(ps)
        return tuple(ct * (cs * n + ss * e) + st * u
                     for n, e, u in zip(north, east, up, strict=False))

    return direction


def fly(spec, *, attitude, rtol=1e-12, atol=None, loads=False):
    """Integrate the flight phase by phase (DOP853, restarting at every phase boundary and,
    for pitch/heading steering, at every knot), applying the drops between phases.

    attitude: "gravity_turn" or {"pitch_deg": (P, K), "heading_deg": (P, K)}.
    atol: None for rtol * (R, R, R, 10, 10, 10, m0), else a number or a 7-vector.
    Returns a dict: y (7,) final state, t (final time), y0, phase_end_states (list of (7,)
    before each phase's drop), phase_start_states (after the previous drop), phases (the
    table), nfev, min_altitude_km (the least altitude at any restart point). With loads=True
    also max_q_kPa, max_q_t_s, max_axial_g, max_axial_t_s: the largest of q and the axial
    load on a dense grid of the solver's dense output (2001 points a segment, ends included,
    the thrust of a burn's own phase at its end)."""
    table = phases(spec)
    y = initial_state(spec)
    y0 = y.copy()
    R = float(spec["planet"]["radius_km"])
    if atol is None:
        atol = rtol * np.array([R, R, R, 10.0, 10.0, 10.0, y[6]])
    gravity = isinstance(attitude, str)
    if gravity:
        if attitude != "gravity_turn":
            raise ValueError(f"unknown attitude {attitude!r}")
    else:
        P_deg = np.asarray(attitude["pitch_deg"], dtype=float)
        H_deg = np.asarray(attitude["heading_deg"], dtype=float)
        if P_deg.ndim != 2 or P_deg.shape[0] != len(table) or H_deg.shape != P_deg.shape:
            raise ValueError(f"pitch/heading must be ({len(table)}, K), got "
                             f"{P_deg.shape} and {H_deg.shape}")
    ends, starts, nfev = [], [], 0
    min_h = np.linalg.norm(y[:3]) - R
    peak = dict(max_q_kPa=-np.inf, max_q_t_s=0.0, max_axial_g=-np.inf, max_axial_t_s=0.0)
    for p, ph in enumerate(table):
        t0, t1 = ph["t0_s"], ph["t1_s"]
        starts.append(y.copy())
        if gravity:
            segs = [(t0, t1, _gravity_turn)]
        else:
            K = P_deg.shape[1]
            if K == 1:
                segs = [(t0, t1, _pitch_heading(t0, t1, P_deg[p, 0], P_deg[p, 0],
                                                H_deg[p, 0], H_deg[p, 0]))]
            else:
                tk = [t0 + (t1 - t0) * j / (K - 1) for j in range(K)]
                tk[-1] = t1
                segs = [(tk[j], tk[j + 1],
                         _pitch_heading(tk[j], tk[j + 1], P_deg[p, j], P_deg[p, j + 1],
                                        H_deg[p, j], H_deg[p, j + 1]))
                        for j in range(K - 1)]
        if ph.get("curve") is not None:
            ign, c = ph["curve"]
            cuts = [ign + float(tc) for tc in c["t_s"] if t0 < ign + float(tc) < t1]
            segs = [(max(ta, x0), min(tb, x1), d) for ta, tb, d in segs
                    for x0, x1 in zip([t0, *cuts], [*cuts, t1], strict=True)
                    if min(tb, x1) > max(ta, x0)]
        for ta, tb, direction in segs:
            rhs = _make_rhs(spec, ph["thrust_kN"], ph["mdot_kgs"], direction, ph.get("curve"))
            sol = solve_ivp(rhs, (ta, tb), y, method="DOP853", rtol=rtol, atol=atol,
                            dense_output=loads)
            if not sol.success:
                raise RuntimeError(f"phase {p}: {sol.message}")
            nfev += sol.nfev
            if loads:
                at = _make_loads(spec, ph["thrust_kN"], direction, ph.get("curve"))
                for t in np.linspace(ta, tb, 2001):
                    q, axial = at(t, sol.y[:, -1] if t == tb else sol.sol(t))
                    if q > peak["max_q_kPa"]:
                        peak.update(max_q_kPa=q, max_q_t_s=float(t))
                    if axial > peak["max_axial_g"]:
                        peak.update(max_axial_g=axial, max_axial_t_s=float(t))
            y = sol.y[:, -1].copy()
            min_h = min(min_h, float(np.min(np.linalg.norm(sol.y[:3], axis=0))) - R)
        ends.append(y.copy())
        y = y.copy()
        y[6] -= ph["drop_kg"]
    # the last phase drops nothing: y is the final state
    return dict(y=ends[-1].copy(), t=table[-1]["t1_s"], y0=y0, phase_end_states=ends,
                phase_start_states=starts, phases=table, nfev=nfev, min_altitude_km=min_h,
                **(peak if loads else {}))


# ----------------------------------------------------------------------------- examples

# A site for gravity-turn flights of two_stage and core_with_boosters: with a slower or steeper
# start the turn is ill-conditioned (a 1e-12 change of v0 moves the end state by up to ~1e-9)
# or the vehicle falls back below the ground.
GRAVITY_TURN_SITE = dict(v0_kms=0.2, gamma0_deg=88.0)

EARTH = dict(mu_km3_s2=398600.4418, radius_km=6378.137, rotation_rad_s=7.2921159e-5,
             rho0_kgm3=1.225, scale_height_km=7.2)


def two_stage(*, v0_kms=0.01, gamma0_deg=89.0):
    """An Electron-like small two-stage vehicle from latitude 10 deg on the turning Earth.
    Liftoff mass 12,525 kg, thrust 190 kN: T/W 1.55. Burns 150 s then 270 s, no coast.
    With the default site (0.01 km/s at 89 deg) a gravity turn falls back below the ground;
    fly gravity turns with two_stage(**GRAVITY_TURN_SITE)."""
    return dict(
        planet=dict(EARTH),
        site=dict(latitude_deg=10.0, longitude_deg=30.0, azimuth_deg=90.0, v0_kms=v0_kms,
                  gamma0_deg=gamma0_deg),
        payload_kg=300.0, reference_area_m2=1.13, drag_coefficient=0.4,
        stages=[
            dict(propellant_kg=9000.0, structure_kg=950.0, thrust_kN=190.0, mdot_kgs=60.0,
                 cutoff=None, coast_before_s=0.0, boosters=[]),
            dict(propellant_kg=2025.0, structure_kg=250.0, thrust_kN=25.8, mdot_kgs=7.5,
                 cutoff=None, coast_before_s=0.0, boosters=[]),
        ])


def four_stage(*, v0_kms=0.01, gamma0_deg=89.0):
    """A Scout/Minotaur-like four-stage solid vehicle: coasts of 5 s before stage 3 and 20 s
    before stage 4, a free cutoff of stage 4 at 25 s (burnout 32 s). Liftoff 20,487 kg,
    470 kN: T/W 2.34."""
    return dict(
        planet=dict(EARTH),
        site=dict(latitude_deg=37.8, longitude_deg=-75.5, azimuth_deg=90.0, v0_kms=v0_kms,
                  gamma0_deg=gamma0_deg),
        payload_kg=200.0, reference_area_m2=0.8, drag_coefficient=0.4,
        stages=[
            dict(propellant_kg=12800.0, structure_kg=1400.0, thrust_kN=470.0, mdot_kgs=160.0,
                 cutoff=None, coast_before_s=0.0, boosters=[]),
            dict(propellant_kg=3700.0, structure_kg=700.0, thrust_kN=280.0, mdot_kgs=100.0,
                 cutoff=None, coast_before_s=0.0, boosters=[]),
            dict(propellant_kg=1170.0, structure_kg=215.0, thrust_kN=83.0, mdot_kgs=32.5,
                 cutoff=None, coast_before_s=5.0, boosters=[]),
            dict(propellant_kg=272.0, structure_kg=30.0, thrust_kN=25.5, mdot_kgs=8.5,
                 cutoff=25.0, coast_before_s=20.0, boosters=[]),
        ])


def core_with_boosters(*, v0_kms=0.0, gamma0_deg=90.0):
    """The Betts Delta III: 9 solid boosters (6 at liftoff, 3 at 75.2 s), the core stage 1
    (261 s) and stage 2 with a free cutoff at 600 s (burnout 700 s), payload 4,164 kg,
    from latitude 28.5 deg, launched from rest (v0_kms = 0; a gravity turn needs v0_kms > 0).
    Liftoff 301,454 kg, 4,854.1 kN: T/W 1.64. Fly gravity turns with
    core_with_boosters(**GRAVITY_TURN_SITE)."""
    booster = dict(propellant_kg=17010.0, structure_kg=19290.0 - 17010.0, thrust_kN=628.5,
                   mdot_kgs=17010.0 / 75.2)
    return dict(
        planet=dict(mu_km3_s2=3.986012e5, radius_km=6378.145, rotation_rad_s=7.29211585e-5,
                    rho0_kgm3=1.225, scale_height_km=7.2),
        site=dict(latitude_deg=28.5, longitude_deg=0.0, azimuth_deg=90.0, v0_kms=v0_kms,
                  gamma0_deg=gamma0_deg),
        payload_kg=4164.0, reference_area_m2=4.0 * math.pi, drag_coefficient=0.5,
        stages=[
            dict(propellant_kg=95550.0, structure_kg=104380.0 - 95550.0, thrust_kN=1083.1,
                 mdot_kgs=95550.0 / 261.0, cutoff=None, coast_before_s=0.0,
                 boosters=[dict(booster, count=6, ignition_s=0.0),
                           dict(booster, count=3, ignition_s=75.2)]),
            dict(propellant_kg=16820.0, structure_kg=19300.0 - 16820.0, thrust_kN=110.094,
                 mdot_kgs=16820.0 / 700.0, cutoff=600.0, coast_before_s=0.0, boosters=[]),
        ])


def coast_only(*, orbit_s=3000.0):
    """Vacuum, no rotation, no thrust: a 500 km circular-ish orbit over three phases
    (a zero-thrust stage 1 cut off at 100 s, a coast of `orbit_s`, a zero-thrust stage 2 cut
    off at 2000 s). The energy v^2/2 - mu/r and the angular momentum must be conserved."""
    pl = dict(EARTH, rotation_rad_s=0.0, rho0_kgm3=0.0)
    r0 = pl["radius_km"] + 500.0
    v = math.sqrt(pl["mu_km3_s2"] / r0) * 1.05  # a little elliptical
    zero = dict(propellant_kg=0.0, structure_kg=100.0, thrust_kN=0.0, mdot_kgs=0.0,
                boosters=[])
    return dict(
        planet=pl,
        site=dict(latitude_deg=20.0, longitude_deg=40.0, azimuth_deg=60.0, v0_kms=v,
                  gamma0_deg=3.0, r0_km=r0),
        payload_kg=500.0, reference_area_m2=1.0, drag_coefficient=0.5,
        stages=[dict(zero, cutoff=100.0, coast_before_s=0.0),
                dict(zero, cutoff=2000.0, coast_before_s=orbit_s)])


def pitch_program(spec, K, *, pitch_start_deg=89.0, pitch_end_deg=0.0, heading_deg=90.0):
    """pitch_deg, heading_deg of shape (P, K): the pitch linear in the flight's time from
    pitch_start_deg at t = 0 to pitch_end_deg at the end of the flight, sampled at each phase's
    K knots (so the interpolated program is continuous across phases); heading constant."""
    table = phases(spec)
    T = table[-1]["t1_s"]
    s = np.linspace(0.0, 1.0, K) if K > 1 else np.zeros(1)
    P = len(table)
    pitch = np.empty((P, K))
    for p, ph in enumerate(table):
        t = ph["t0_s"] + (ph["t1_s"] - ph["t0_s"]) * s
        pitch[p] = pitch_start_deg + (pitch_end_deg - pitch_start_deg) * (t / T)
    return pitch, np.full((P, K), float(heading_deg))


# ----------------------------------------------------------------------------- self-checks

def _print_table(name, table):
    print(f"{name}: {len(table)} phases")
    for i, ph in enumerate(table):
        print(f"  {i}: [{ph['t0_s']:9.4f}, {ph['t1_s']:9.4f}] s  stage {ph['stage']}  "
              f"{ph['kind']:5s} T {ph['thrust_kN']:9.3f} kN  mdot {ph['mdot_kgs']:10.5f} kg/s  "
              f"drop {ph['drop_kg']:9.3f} kg")


def _mass_check(spec, res):
    """Mass at each phase end by hand: m0 - sum(mdot dt) - sum(earlier drops)."""
    m = initial_mass(spec)
    worst = 0.0
    for ph, y in zip(res["phases"], res["phase_end_states"], strict=False):
        m -= ph["mdot_kgs"] * (ph["t1_s"] - ph["t0_s"])
        worst = max(worst, abs(y[6] - m) / m)
        m -= ph["drop_kg"]
    return worst


def _energy(spec, y):
    mu = spec["planet"]["mu_km3_s2"]
    return 0.5 * float(y[3:6] @ y[3:6]) - mu / float(np.linalg.norm(y[:3]))


if __name__ == "__main__":
    np.set_printoptions(precision=16, linewidth=150)
    K = 5
    runs = [("two_stage", two_stage, lambda: two_stage(**GRAVITY_TURN_SITE)),
            ("four_stage", four_stage, four_stage),
            ("core_with_boosters", core_with_boosters,
             lambda: core_with_boosters(**GRAVITY_TURN_SITE))]
    for name, build, build_gt in runs:
        spec = build()
        _print_table(name, phases(spec))
        print(f"  m0 = {initial_mass(spec):.3f} kg")
        for label, sp, att in [(f"pitch/heading K={K}", spec, pitch_program(spec, K)),
                               ("gravity_turn", build_gt(), "gravity_turn")]:
            if isinstance(att, tuple):
                att = dict(pitch_deg=att[0], heading_deg=att[1])
            tic = time.perf_counter()
            res = fly(sp, attitude=att)
            wall = time.perf_counter() - tic
            y = res["y"]
            R = sp["planet"]["radius_km"]
            print(f"  {label}: t = {res['t']} s, wall {wall:.2f} s, nfev {res['nfev']}, "
                  f"h = {np.linalg.norm(y[:3]) - R:.6f} km, min h {res['min_altitude_km']:.6f} km, "
                  f"mass check {_mass_check(sp, res):.1e}")
            print("    y =", repr(y))
    spec = core_with_boosters()
    tab = phases(spec)
    assert [round(p["t1_s"], 9) for p in tab] == [75.2, 150.4, 261.0, 861.0], tab
    assert np.allclose([p["drop_kg"] for p in tab], [6 * 2280, 3 * 2280, 8830, 0], rtol=0,
                       atol=1e-9)
    spec = coast_only()
    _print_table("coast_only", phases(spec))
    tic = time.perf_counter()
    res = fly(spec, attitude=dict(pitch_deg=np.zeros((3, 3)), heading_deg=np.zeros((3, 3))))
    e = [_energy(spec, y) for y in [res["y0"]] + res["phase_end_states"]]
    h = [np.cross(y[:3], y[3:6]) for y in [res["y0"]] + res["phase_end_states"]]
    print(f"  energy {e}, relative drift {max(abs(x - e[0]) for x in e) / abs(e[0]):.2e}; "
          f"angular momentum drift "
          f"{max(np.linalg.norm(x - h[0]) for x in h) / np.linalg.norm(h[0]):.2e}; "
          f"mass {res['y'][6]} (expect 700 - 100 = 600); wall {time.perf_counter() - tic:.2f} s")


def curve_stage(*, v0_kms=0.01, gamma0_deg=89.0):
    """A two-stage vehicle whose first stage is a solid motor's thrust curve (thrust and mass
    flow linear between knots, 9,000 kg of propellant over 150 s), the second a liquid stage
    with a free cutoff, from latitude 5 deg on the turning Earth (no pressure thrust: the
    curve's exit area is 0). The curve starts above the liftoff weight (about 120 kN): from 0
    it would sink back below the ground while it builds up, which a flight with the ground
    (`fly_staged`) ends as an impact."""
    t = [0.0, 5.0, 60.0, 140.0, 150.0]
    thrust = [150.0, 200.0, 190.0, 150.0, 0.0]
    area = float(np.trapezoid(thrust, t))
    mdot = [9000.0 * f / area for f in thrust]
    spec = two_stage(v0_kms=v0_kms, gamma0_deg=gamma0_deg)
    spec["site"]["latitude_deg"] = 5.0
    spec["stages"][0] = dict(propellant_kg=9000.0, structure_kg=950.0,
                             curve=dict(t_s=t, thrust_kN=thrust, mdot_kgs=mdot),
                             cutoff=None, coast_before_s=0.0, boosters=[])
    spec["stages"][1]["cutoff"] = 250.0
    return spec
