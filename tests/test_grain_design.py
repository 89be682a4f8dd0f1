"""Grains designed to a thrust profile: a known grain is recovered from its own thrust curve,
the propellant mass is met exactly, the pressure limit holds and a brute-force scan finds no
better geometry under it, and bad input is one line naming the argument."""

import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.model import motors

DATA = Path(__file__).parent / "data" / "motors" / "openmotor"
BASE = motors.load_ric(DATA / "simple.ric")  # openMotor's test motor: its propellant and D
PROP = BASE.propellant
D = float(BASE.grains[0].diameter_m)
MP = float(BASE.propellant_kg)
AMBIENT = 101325.0


def _profile(core_fraction, throat_m, expansion=8.0, n=60):
    """(t, thrust) of a known two-segment stack at 1 atm, sampled past its burnout."""
    truth = aj.bates_stack(PROP, MP, diameter_m=D, segments=2, core_fraction=core_fraction,
                           throat_m=throat_m, exit_m=throat_m * math.sqrt(expansion))
    sim = motors.simulate(truth, knots=33)
    t = np.linspace(0.0, 1.1 * float(sim.burn_time_s), n)
    return t, np.asarray(motors.thrust_at(sim.table, t, AMBIENT)), sim


@pytest.mark.parametrize("enforce", [False, True])
@pytest.mark.parametrize("core_fraction, throat_m", [(0.35, 0.012), (0.55, 0.016),
                                                     (0.2, 0.009)])
def test_recovers_a_known_grain_from_its_thrust(core_fraction, throat_m, enforce):
    # The truths' port ratios are 5.9, 8.2 and 3.4: an enforced bound of 2 leaves them alone.
    t, thrust, _ = _profile(core_fraction, throat_m)
    fit = aj.fit_grain(t, thrust, PROP, MP, diameter_m=D, segments=2, ambient_Pa=AMBIENT,
                       enforce_port_ratio=enforce)
    assert fit.status == aj.GrainFitStatus.CONVERGED
    # From the default starts, whatever the truth: 1e-9 relative (1e-12 seen).
    assert fit.core_fraction == pytest.approx(core_fraction, rel=1e-9)
    assert fit.throat_m == pytest.approx(throat_m, rel=1e-9)
    assert fit.relative_rms < 1e-10
    # The mass is met by construction, through the segment length.
    assert fit.propellant_kg == pytest.approx(MP, rel=1e-12)


def test_kn_at_pressure_inverts_the_chamber_pressure():
    for p in (0.5e6, 3e6, 6e6):
        kn = aj.design.kn_at_pressure(PROP, p)
        assert float(motors.chamber_pressure(PROP, kn)) == pytest.approx(p, rel=1e-12)


def _cost(setup, z, t, thrust):
    sim = motors.simulate(setup.motor(z), knots=33)
    r = (motors.thrust_at(sim.table, t, AMBIENT) - thrust) / np.max(thrust)
    return jnp.sum(r * r)


@pytest.mark.slow
def test_pressure_limit_holds_and_a_scan_finds_nothing_better_under_it():
    from ascent_jax.design._grain import _Setup

    t, thrust, sim = _profile(0.35, 0.012)
    limit = 0.7 * float(np.max(sim.pressure_Pa))  # the truth breaks it: the limit binds
    fit = aj.fit_grain(t, thrust, PROP, MP, diameter_m=D, segments=2, ambient_Pa=AMBIENT,
                       max_pressure_Pa=limit)
    assert fit.status == aj.GrainFitStatus.CONVERGED
    assert fit.peak_pressure_Pa <= limit
    assert fit.relative_rms > 1e-3  # it cannot follow the profile any more
    # Brute force: a grid over every geometry the limit allows (core fraction × throat wider
    # than the limit's), each simulated; none fits better than the optimiser's answer.
    setup = _Setup(propellant=PROP, propellant_kg=jnp.asarray(MP), diameter_m=jnp.asarray(D),
                   kn_max=aj.design.kn_at_pressure(PROP, limit), ambient_Pa=jnp.asarray(AMBIENT),
                   expansion=jnp.asarray(8.0), min_port_ratio=jnp.asarray(2.0), segments=2)
    z0 = np.linspace(-3.0, 3.0, 25)       # core fraction 0.09 .. 0.91
    z1 = np.linspace(-6.0, 2.0, 25)       # throat area 1.0025 .. 8.4 × the limit's
    grid = jnp.asarray(np.stack(np.meshgrid(z0, z1), -1).reshape(-1, 2))
    costs = np.asarray(jax.jit(jax.vmap(lambda z: _cost(setup, z, t, thrust)))(grid))
    best = float(fit.relative_rms) ** 2 * t.size
    assert best <= np.min(costs[np.isfinite(costs)]) * (1.0 + 1e-6)


def test_a_burn_longer_than_the_web_allows_is_flagged_not_followed():
    # Ten times the burn of the known stack at a tenth of its thrust: the web is too thin, and
    # the least-squares fit widens the throat until the chamber nears ambient pressure. That is
    # no motor to build: the status says so.
    t, thrust, _ = _profile(0.35, 0.012)
    fit = aj.fit_grain(10.0 * t, 0.1 * thrust, PROP, MP, diameter_m=D, segments=2,
                       ambient_Pa=AMBIENT)
    assert fit.status == aj.GrainFitStatus.PORT_RATIO_LOW
    assert fit.port_ratio < 2.0
    assert fit.port_ratio == pytest.approx((fit.core_fraction * D / fit.throat_m) ** 2,
                                           rel=1e-12)


def _null_rms(thrust):
    """The RMS error of a motor with no thrust at all, N: the profile's own RMS."""
    return float(np.sqrt(np.mean(np.asarray(thrust) ** 2)))


def test_a_profile_no_grain_can_follow_is_residual_high_not_converged():
    # Two pulses with nothing between them: a BATES grain burns without a pause, so the best
    # stack Levenberg–Marquardt converges on is far off (it was reported converged).
    t, thrust, sim = _profile(0.35, 0.012)
    burn = float(sim.burn_time_s)
    pulses = np.where((t < 0.3 * burn) | ((t > 0.7 * burn) & (t < burn)), np.max(thrust), 0.0)
    fit = aj.fit_grain(t, pulses, PROP, MP, diameter_m=D, segments=2, ambient_Pa=AMBIENT)
    assert fit.status == "residual_high"
    assert fit.status == aj.GrainFitStatus.RESIDUAL_HIGH
    assert fit.thrust_rms_N > aj.design._grain.FOLLOW_LIMIT * _null_rms(pulses)
    assert fit.port_ratio >= 2.0  # not the port: the profile's shape


@pytest.mark.slow
def test_a_1000_s_profile_with_the_port_enforced_is_port_ratio_low():
    # The known stack's impulse spread over 1,000 s (it burns 4.3 s): the web is far too thin.
    # The best motor inside the port's bound burns about 5 s and misses the profile by more
    # than a motor with no thrust would; it was reported converged. The README promises
    # port_ratio_low, with the best motor that can be built.
    t, thrust, sim = _profile(0.35, 0.012)
    impulse = float(motors.total_impulse(sim.table))
    t_long = np.linspace(0.0, 1000.0, t.size)
    flat = np.full(t.size, impulse / 1000.0)
    fit = aj.fit_grain(t_long, flat, PROP, MP, diameter_m=D, segments=2, ambient_Pa=AMBIENT,
                       enforce_port_ratio=True)
    assert fit.status == aj.GrainFitStatus.PORT_RATIO_LOW
    assert fit.port_ratio >= 2.0 * (1.0 - 1e-9)  # buildable: the bound held
    assert fit.burn_time_s < 0.1 * t_long[-1]
    assert fit.thrust_rms_N > aj.design._grain.FOLLOW_LIMIT * _null_rms(flat)


@pytest.mark.parametrize("change, match", [
    (dict(t_s=[0.0, 1.0, 1.0, 2.0]), r"t_s\[2\] = 1 is not after"),
    (dict(thrust_N=[1.0, -1.0, 1.0, 1.0]), "thrust_N"),
    (dict(propellant_kg=-1.0), "propellant_kg"),
    (dict(segments=0), "segments"),
    (dict(core_fraction=0.99), "core_fraction"),
    (dict(max_pressure_Pa=0.0), "max_pressure_Pa"),
    (dict(expansion=0.5), "expansion"),
    (dict(min_port_ratio=0.5), "min_port_ratio"),
    (dict(restarts=-1), "restarts"),
    (dict(core_fraction=()), "core_fraction"),
])
def test_bad_input_is_one_line_naming_the_argument(change, match):
    args = dict(t_s=[0.0, 1.0, 2.0, 3.0], thrust_N=[1.0, 2.0, 2.0, 1.0], propellant_kg=MP,
                segments=2, core_fraction=0.4, max_pressure_Pa=None, expansion=8.0,
                min_port_ratio=2.0, restarts=1)
    args.update(change)
    with pytest.raises(ValueError, match=match) as err:
        aj.fit_grain(args.pop("t_s"), args.pop("thrust_N"), PROP, args.pop("propellant_kg"),
                     diameter_m=D, **args)
    assert "\n" not in str(err.value)


@pytest.mark.slow
def test_a_fit_out_of_steps_is_max_steps_with_its_last_iterate():
    # (It was reported as failed: optimistix names a least-squares step limit as the
    # nonlinear solver's.)
    t, thrust, _ = _profile(0.35, 0.012)
    fit = aj.fit_grain(t, thrust, PROP, MP, diameter_m=D, segments=2, ambient_Pa=AMBIENT,
                       core_fraction=0.6, restarts=0, max_steps=2)
    assert fit.status == aj.GrainFitStatus.MAX_STEPS
    assert fit.steps == 2 and fit.relative_rms > 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("p_max", [None, 5e6])
def test_an_enforced_port_ratio_holds_and_a_scan_finds_nothing_better_inside_it(p_max):
    import dataclasses

    from ascent_jax.design._grain import _Setup, feasible_cores

    # The profile ten times longer than the web allows (previous test): with the port ratio
    # enforced, the fit is the best motor that can be built. It misses the profile by about
    # as much as no thrust would, so the status is port_ratio_low (it was converged).
    t, thrust, sim = _profile(0.35, 0.012)
    t, thrust = 10.0 * t, 0.1 * thrust
    # (With a limit, both bounds shape the throat's variable; the port binds, not the limit.)
    fit = aj.fit_grain(t, thrust, PROP, MP, diameter_m=D, segments=2, ambient_Pa=AMBIENT,
                       max_pressure_Pa=p_max, enforce_port_ratio=True, max_steps=400)
    assert fit.status == aj.GrainFitStatus.PORT_RATIO_LOW
    assert fit.thrust_rms_N > aj.design._grain.FOLLOW_LIMIT * _null_rms(thrust)
    assert fit.port_ratio >= 2.0 * (1.0 - 1e-9)
    if p_max is not None:
        assert fit.peak_pressure_Pa <= p_max
    # Brute force over the geometries both bounds allow (core fraction × throat between them).
    setup = _Setup(propellant=PROP, propellant_kg=jnp.asarray(MP), diameter_m=jnp.asarray(D),
                   kn_max=None if p_max is None else aj.design.kn_at_pressure(PROP, p_max),
                   ambient_Pa=jnp.asarray(AMBIENT), expansion=jnp.asarray(8.0),
                   min_port_ratio=jnp.asarray(2.0), segments=2, enforce_port_ratio=True)
    setup = dataclasses.replace(setup, core_range=feasible_cores(setup))
    assert fit.core_fraction >= setup.core_range[0] and fit.core_fraction <= setup.core_range[1]
    z0 = np.linspace(-4.0, 4.0, 25)        # core fraction across the range where both hold
    z1 = np.linspace(-8.0, 12.0, 25)       # throat area from its lower bound to its upper
    grid = jnp.asarray(np.stack(np.meshgrid(z0, z1), -1).reshape(-1, 2))
    costs = np.asarray(jax.jit(jax.vmap(lambda z: _cost(setup, z, t, thrust)))(grid))
    best = float(fit.relative_rms) ** 2 * t.size
    assert best <= np.min(costs[np.isfinite(costs)]) * (1.0 + 1e-6)
