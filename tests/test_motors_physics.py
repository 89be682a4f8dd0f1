"""Motor physics against closed forms, finite differences and each other.

- A tube (BATES with both ends inhibited) has a burning area linear in the web, so with
  Saint-Robert's law the time to any web depth, the pressure, the thrust and the impulse are
  closed forms (below): the ODE in web distance to 1e-8. An end burner (constant area) too.
- The exit pressure ratio of the closed forms comes from scipy's brentq on the area-Mach
  relation (independent of the Newton iteration in the model).
- Gradients of burn time and impulse (forward and reverse mode) against central finite
  differences.
- A constant-thrust table flown through thrust_at / mdot_at against the ConstantMotor.
- A grain's cubic table against the tube's closed form (fourth-order convergence, the knots'
  rates) and its integrals against scipy's quad.
"""

import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

from ascent_jax.model import motors as M

R = 8314.462618
PROP = dict(density_kgm3=1700.0, a=5.0e-5, n=0.35, k=1.2, T_K=3000.0, M_gmol=24.0)


def nozzle(throat=0.02):
    """Expansion ratio 6.25 and throat length / diameter 0.25 whatever the throat."""
    return M.Nozzle(throat_m=throat, exit_m=2.5 * throat, efficiency=0.95, divergence_deg=12.0,
                    throat_length_m=0.25 * throat)


def pressure_ratio(k, eps):
    """p_e / p_c on the supersonic branch, by brentq on A/A*(M) = eps (independent)."""
    def area(m):
        return (1 / m) * ((2 / (k + 1)) * (1 + (k - 1) / 2 * m * m)) ** ((k + 1) / (2 * (k - 1)))
    mach = brentq(lambda m: area(m) - eps, 1.0 + 1e-12, 100.0, xtol=1e-15, rtol=1e-15)
    return (1 + (k - 1) / 2 * mach ** 2) ** (-k / (k - 1))


def thrust_constants(throat, k):
    """F = alpha P - beta p_a for openMotor's losses (nozzle.py) on `nozzle(throat)`."""
    at, ae = math.pi / 4 * throat ** 2, math.pi / 4 * (2.5 * throat) ** 2
    pr = pressure_ratio(k, 2.5 ** 2)
    mom = math.sqrt(2 * k * k / (k - 1) * (2 / (k + 1)) ** ((k + 1) / (k - 1))
                    * (1 - pr ** ((k - 1) / k)))
    factor = (1 + math.cos(math.radians(12.0))) / 2 * (0.99 - 0.0333 * 0.25) * 0.95
    alpha = factor * (0.99 * (mom * at + pr * ae) + 0.01 * at)
    return alpha, factor * 0.99 * ae, at


def cstar(k=1.2, t=3000.0, m=24.0):
    return math.sqrt(R / m * t / k) / (2 / (k + 1)) ** ((k + 1) / (2 * (k - 1)))


def rel(a, b):
    return np.max(np.abs(np.asarray(a, float) - np.asarray(b, float)) / np.abs(np.asarray(b)))


def test_tube_matches_the_closed_form_to_1e_8():
    big_d, length, d, thres, pa = 0.1, 0.5, 0.04, 1e-4, 101325.0
    motor = M.GrainMotor((M.Tube(big_d, length, d),), M.Propellant(**PROP), nozzle(),
                         ambient_Pa=pa, web_threshold_m=thres)
    res = motor.simulate()
    rho, a, n = PROP["density_kgm3"], PROP["a"], PROP["n"]
    alpha, beta, at = thrust_constants(0.02, PROP["k"])
    big_k = rho * a * cstar() / at
    m = n / (1 - n)
    w = np.asarray(res.web_m)
    wb = (big_d - d) / 2 - thres
    assert abs(w[-1] - wb) < 1e-15 and w[0] == 0.0
    time = ((big_k * math.pi * length) ** -m / a
            * ((d + 2 * w) ** (1 - m) - d ** (1 - m)) / (2 * (1 - m)))
    area = math.pi * (d + 2 * w) * length
    p = (big_k * area) ** (1 / (1 - n))
    assert float(res.table.t_s[0]) == 0.0
    assert rel(res.table.t_s[1:], time[1:]) < 1e-8
    assert rel(res.burn_time_s, time[-1]) < 1e-8
    assert rel(res.pressure_Pa, p) < 1e-12
    assert rel(res.kn, area / at) < 1e-12
    assert rel(res.table.thrust_N, alpha * p) < 1e-12
    assert rel(res.thrust_N, alpha * p - beta * pa) < 1e-12
    assert rel(res.table.mdot_kgs, rho * area * a * p ** n) < 1e-12
    p_dt = big_k * math.pi * length / a * (d * wb + wb * wb)  # ∫ P dt = ∫ K A / a dw
    assert rel(res.vacuum_impulse_Ns, alpha * p_dt) < 1e-8
    assert rel(res.total_impulse_Ns, alpha * p_dt - beta * pa * time[-1]) < 1e-8
    assert rel(res.expended_kg, rho * length * math.pi / 4 * ((d + 2 * wb) ** 2 - d ** 2)) < 1e-12
    assert rel(res.propellant_kg, rho * length * math.pi / 4 * (big_d ** 2 - d ** 2)) < 1e-12
    # The table's own integral (the cubic pieces on 33 knots, measured 2e-10) is close to the
    # ODE's quadrature.
    assert rel(M.total_impulse(res.table, pa), res.total_impulse_Ns) < 1e-9


def _tube_in_closed_form(t, big_d=0.1, length=0.5, d=0.04, pa=101325.0):
    """Thrust at `pa` (N), mass flow (kg/s) and vacuum thrust's rate (N/s) of the tube of
    `test_tube_matches_the_closed_form_to_1e_8` at times t (s): the web w(t) by inverting the
    closed-form time to depth, then P(w), r = a Pⁿ and dF/dt = α dP/dw · r."""
    rho, a, n = PROP["density_kgm3"], PROP["a"], PROP["n"]
    alpha, beta, at = thrust_constants(0.02, PROP["k"])
    big_k = rho * a * cstar() / at
    m = n / (1 - n)
    x = d ** (1 - m) + 2 * (1 - m) * np.asarray(t) * a * (big_k * math.pi * length) ** m
    w = (x ** (1 / (1 - m)) - d) / 2
    area = math.pi * (d + 2 * w) * length
    p = (big_k * area) ** (1 / (1 - n))
    r = a * p ** n
    return alpha * p - beta * pa, rho * area * r, alpha * p / (1 - n) * 2 / (d + 2 * w) * r


@pytest.mark.slow
def test_the_grain_table_converges_at_fourth_order_to_the_closed_form():
    """The tube's table against its closed form at 5,001 times of the burn: the thrust and mass
    flow between knots are fourth order in the knot spacing (error ratio per halving > 12;
    measured 13-15.5, where straight lines between the same knots give 4), within 1e-9 of
    their peaks at the default 33 knots (measured 4.5e-10), and the knots' rates are the
    closed form's to 1e-9 (the ODE's tolerance; measured 3e-10)."""
    motor = M.GrainMotor((M.Tube(0.1, 0.5, 0.04),), M.Propellant(**PROP), nozzle(),
                         ambient_Pa=101325.0, web_threshold_m=1e-4)
    errors = []
    for knots in (5, 9, 17, 33):
        table = motor.simulate(knots=knots).table
        assert float(table.cubic) == 1.0
        t = np.linspace(0.0, float(table.burn_time_s), 5001)
        thrust, mdot, _ = _tube_in_closed_form(t)
        errors.append(max(np.max(np.abs(np.asarray(M.thrust_at(table, t, 101325.0)) - thrust))
                          / thrust.max(),
                          np.max(np.abs(np.asarray(M.mdot_at(table, t)) - mdot)) / mdot.max()))
    ratios = np.asarray(errors[:-1]) / np.asarray(errors[1:])
    assert np.all(ratios > 12.0), ratios
    assert errors[-1] < 1e-9
    rate = _tube_in_closed_form(np.asarray(table.t_s))[2]
    assert np.max(np.abs(np.asarray(table.thrust_rate) - rate)) < 1e-9 * np.max(np.abs(rate))
    # The line through the same knots: second order only.
    line = eqx.tree_at(lambda x: x.cubic, table, jnp.zeros(()))
    assert np.max(np.abs(np.asarray(M.thrust_at(line, t, 101325.0)) - thrust)) > 1e4 * errors[-1]


def test_a_cubic_tables_integrals_are_exact():
    """`expended_mass` and `total_impulse` of a cubic table (a grain's, with a jump) against
    scipy's quad of `mdot_at` and `thrust_at` on each knot interval: 1e-12 relative."""
    from scipy.integrate import quad

    grains = (M.BatesGrain(0.0831, 0.04, 0.0318), M.BatesGrain(0.0831, 0.14, 0.0318))
    table = M.GrainMotor(grains, M.Propellant(**PROP), M.Nozzle(0.0165, 0.04, 0.9, 15.0),
                         web_threshold_m=2.54e-4).table()
    t = np.asarray(table.t_s)
    assert np.any(np.diff(t) == 0)
    mdot = jax.jit(M.mdot_at)
    thrust = jax.jit(M.thrust_at)
    pieces = [(a, b) for a, b in zip(t[:-1], t[1:], strict=True) if b > a]
    mass = sum(quad(lambda x: float(mdot(table, x)), a, b, epsabs=0, epsrel=1e-13)[0]
               for a, b in pieces)
    impulse = sum(quad(lambda x: float(thrust(table, x, 50e3)), a, b, epsabs=0,
                       epsrel=1e-13)[0] for a, b in pieces)
    assert rel(M.expended_mass(table), mass) < 1e-12
    assert rel(M.total_impulse(table, 50e3), impulse) < 1e-12


def test_end_burner_has_constant_pressure_and_closed_form_burn_time():
    big_d, length, thres = 0.05, 0.2, 2.54e-5  # Kn 278: 10.7 MPa for 13.9 s
    motor = M.GrainMotor((M.EndBurner(big_d, length),), M.Propellant(**PROP), nozzle(0.003),
                         ambient_Pa=0.0, web_threshold_m=thres)
    res = motor.simulate()
    alpha, _, at = thrust_constants(0.003, PROP["k"])
    kn = math.pi / 4 * big_d ** 2 / at
    p = (kn * PROP["density_kgm3"] * PROP["a"] * cstar()) ** (1 / (1 - PROP["n"]))
    burn = (length - thres) / (PROP["a"] * p ** PROP["n"])
    assert rel(res.pressure_Pa, np.full(res.pressure_Pa.shape, p)) < 1e-12
    assert rel(res.burn_time_s, burn) < 1e-10
    assert rel(res.total_impulse_Ns, alpha * p * burn) < 1e-10
    assert rel(M.total_impulse(res.table), alpha * p * burn) < 1e-10


def simple_motor():
    return M.load_ric(__import__("pathlib").Path(__file__).parent / "data" / "motors" /
                      "openmotor" / "simple.ric")


def burn_and_impulse(motor, core, throat, adjoint=None):
    m = eqx.tree_at(lambda m: (m.grains[0].core_diameter_m, m.nozzle.throat_m), motor,
                    (core, throat))
    res = M.simulate(m, adjoint=adjoint)
    return jnp.stack([res.burn_time_s, res.total_impulse_Ns])


def finite_differences(motor):
    """d(burn time, impulse)/d(core, throat) by central differences with step h = 1e-4 × the
    value, Richardson-extrapolated from h and h/2 (truncation O(h⁴) ≈ 1e-16 relative). The
    ODE's rtol = 1e-10 would leave at most ~1e-10/1e-4 = 1e-6 of noise in a quotient if the
    step sequence changed between the two sides (measured: 1e-11 to 6e-11)."""
    x0 = (motor.grains[0].core_diameter_m, motor.nozzle.throat_m)
    out = []
    for arg, x in enumerate(x0):
        def f(v, arg=arg):
            args = list(x0)
            args[arg] = v
            return np.asarray(burn_and_impulse(motor, *args))

        def central(h, f=f, x=x):
            return (f(x + h) - f(x - h)) / (2 * h)

        h = 1e-4 * float(x)
        out.append((4 * central(h / 2) - central(h)) / 3)
    return x0, out


def test_forward_mode_gradients_match_central_finite_differences():
    """jax.jacfwd (diffrax ForwardMode) of burn time and impulse w.r.t. core and throat
    diameter against `finite_differences`: 1e-6 relative."""
    motor = simple_motor()
    x0, fd = finite_differences(motor)
    jac = jax.jit(jax.jacfwd(lambda c, t: burn_and_impulse(motor, c, t, diffrax.ForwardMode()),
                             argnums=(0, 1)))(*x0)
    for arg in range(2):
        assert np.all(np.abs(fd[arg]) > 0)
        assert np.all(np.abs(np.asarray(jac[arg]) - fd[arg]) <= 1e-6 * np.abs(fd[arg]))


@pytest.mark.slow
def test_reverse_mode_gradients_match_central_finite_differences():
    """jax.jacrev through the default adjoint (RecursiveCheckpointAdjoint), as jax.grad uses
    it, against `finite_differences`: 1e-6 relative. Slow: the backward pass compiles in
    ~10-40 s (three times forward mode's)."""
    motor = simple_motor()
    x0, fd = finite_differences(motor)
    # Jitted: an eager jacrev compiles the backward pass op by op (2-3 times longer).
    jac = jax.jit(jax.jacrev(lambda c, t: burn_and_impulse(motor, c, t), argnums=(0, 1)))(*x0)
    for arg in range(2):
        assert np.all(np.abs(np.asarray(jac[arg]) - fd[arg]) <= 1e-6 * np.abs(fd[arg]))


def flown(table):
    """Impulse and mass of a table by 3-point Gauss-Legendre on each knot interval and on one
    burn time after the last knot: exact for piecewise-linear thrust and mass flow."""
    nodes, weights = np.polynomial.legendre.leggauss(3)
    ts = np.concatenate([np.asarray(table.t_s), [2 * float(table.t_s[-1])]])
    impulse = mass = 0.0
    for t0, t1 in zip(ts[:-1], ts[1:], strict=True):
        t = 0.5 * (t1 - t0) * nodes + 0.5 * (t1 + t0)
        w = 0.5 * (t1 - t0) * weights
        impulse += float(jnp.sum(w * M.thrust_at(table, t, 50_000.0)))
        mass += float(jnp.sum(w * M.mdot_at(table, t)))
    return impulse, mass


def test_constant_thrust_curve_flies_as_the_constant_motor():
    motor = M.ConstantMotor(isp_s=263.0, mdot_kgs=380.228, propellant_kg=9000.0)
    curve = M.ThrustCurve(t_s=[0.0, float(motor.burn_time_s)],
                          thrust_N=[float(motor.thrust_N)] * 2, propellant_kg=9000.0)
    want = float(motor.thrust_N * motor.burn_time_s)
    for table in (motor.table(), curve.table()):
        impulse, mass = flown(table)
        assert float(table.burn_time_s) == float(motor.burn_time_s)
        assert abs(impulse - want) <= 1e-12 * want
        assert abs(mass - 9000.0) <= 1e-12 * 9000.0
        assert float(M.thrust_at(table, table.burn_time_s * (1 + 1e-9))) == 0.0
        assert float(M.mdot_at(table, -1e-9)) == 0.0


def test_thrust_at_is_pure_and_differentiable():
    table = M.ThrustCurve(t_s=[0.0, 1.0, 3.0], thrust_N=[10.0, 30.0, 0.0],
                          propellant_kg=1.0).table()
    f = jax.jit(jax.vmap(M.thrust_at, in_axes=(None, 0)))
    np.testing.assert_allclose(f(table, jnp.array([-0.5, 0.0, 0.5, 2.0, 3.0, 3.5])),
                               [0.0, 10.0, 20.0, 15.0, 0.0, 0.0], rtol=1e-15)
    slope = jax.jit(jax.vmap(jax.grad(M.thrust_at, argnums=1), in_axes=(None, 0)))
    np.testing.assert_allclose(slope(table, jnp.array([0.5, 2.0, 3.5])), [20.0, -15.0, 0.0],
                               rtol=1e-15)
    # ṁ ∝ F with ∫ṁ dt = m_p: I = 10 + 30 + 30 = 50 N s (trapezoid), so ṁ(0.5) = 20/50 kg/s.
    assert float(M.mdot_at(table, 0.5)) == pytest.approx(20.0 / 50.0, rel=1e-15)


def test_grain_table_flown_at_ambient_gives_the_simulated_thrust():
    motor = simple_motor()
    res = motor.simulate()
    at_knots = M.thrust_at(res.table, res.table.t_s, res.ambient_Pa)
    np.testing.assert_allclose(at_knots, res.thrust_N, rtol=1e-13)
    vac = M.thrust_at(res.table, res.table.t_s, 0.0)
    np.testing.assert_allclose(vac, res.table.thrust_N, rtol=1e-15)
    assert rel(M.total_impulse(res.table, res.ambient_Pa), res.total_impulse_Ns) < 1e-5
    assert rel(M.expended_mass(res.table), res.expended_kg) < 1e-5
    # The sliver under openMotor's 0.254 mm web threshold stays unburnt.
    assert 0.98 < float(res.expended_kg / res.propellant_kg) < 1.0


@pytest.mark.slow
def test_grains_of_different_webs_burn_out_in_turn_as_in_the_fixed_step_scheme():
    """Two BATES of different lengths: the short one burns out first (thrust jumps down at a
    repeated knot). The ODE against the fixed-step scheme at 1e-4 s (openMotor's scheme step
    for step, test_motors_openmotor): 2e-4 relative. Slow: two more compilations (~12 s)."""
    grains = (M.BatesGrain(0.0831, 0.04, 0.0318), M.BatesGrain(0.0831, 0.14, 0.0318))
    motor = M.GrainMotor(grains, M.Propellant(**PROP), M.Nozzle(0.0165, 0.04, 0.9, 15.0),
                         web_threshold_m=2.54e-4)
    res = motor.simulate()
    fine = motor.simulate_fixed_step(1e-4)
    assert rel(res.burn_time_s, fine.burn_time_s) < 2e-4
    assert rel(res.total_impulse_Ns, fine.total_impulse_Ns) < 2e-4
    t = np.asarray(res.table.t_s)
    jump = np.flatnonzero(np.diff(t) == 0)
    assert jump.size == 1 and res.table.thrust_N[jump[0] + 1] < 0.9 * res.table.thrust_N[jump[0]]


def test_propellant_tabs_follow_openmotors_rule():
    # openMotor test/unit/propellant.py: in range and out of range.
    two = M.Propellant(1650, a=[1.467e-05, 1e-05], n=[0.382, 0.3], k=1.25, T_K=3500,
                       M_gmol=23.67, min_pressure_Pa=[0, 7e6], max_pressure_Pa=[6.895e6, 1.379e7])
    from ascent_jax.model.motors._propellant import combustion_tab
    assert [int(combustion_tab(two, p)) for p in (8e5, 6.9e5, 8e6, 8e10, 6.92e6, 6.96e6)] == \
        [0, 0, 1, 1, 0, 1]
    with pytest.raises(ValueError, match=r"max_pressure_Pa\[0\] = 0"):
        M.Propellant(1650, a=1.4e-5, n=0.38, k=1.25, T_K=3500, M_gmol=23.67,
                     min_pressure_Pa=[6.895e6, 6.895e6], max_pressure_Pa=[0, 1.379e7])
    with pytest.raises(ValueError, match="overlaps"):
        M.Propellant(1650, a=1.4e-5, n=0.38, k=1.25, T_K=3500, M_gmol=23.67,
                     min_pressure_Pa=[0, 6e6], max_pressure_Pa=[6.895e6, 1.379e7])


@pytest.mark.parametrize("make, needle", [
    (lambda: M.BatesGrain(0.05, 0.1, 0.05), "core_diameter_m = 0.05 is outside the valid range"),
    (lambda: M.Propellant(1700, 5e-5, 1.0, 1.2, 3000, 24), "Propellant.n[0] = 1 is outside"),
    (lambda: M.Nozzle(0.02, 0.01), "Nozzle.exit_m = 0.01"),
    (lambda: M.ConstantMotor(263, -1, 10), "ConstantMotor.mdot_kgs = -1"),
    (lambda: M.ThrustCurve(t_s=[0, 1, 1], thrust_N=[0, 1, 0], propellant_kg=1), "t_s[2] = 1"),
    (lambda: M.GrainMotor((M.BatesGrain(0.05, 0.1, 0.02), M.EndBurner(0.05, 0.1)),
                          M.Propellant(**PROP), nozzle()), "grains[1] = 'EndBurner' must be"),
])
def test_misuse_is_a_one_line_error_naming_field_and_value(make, needle):
    with pytest.raises(ValueError) as err:
        make()
    assert needle in str(err.value) and "\n" not in str(err.value)
