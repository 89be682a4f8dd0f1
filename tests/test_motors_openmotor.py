"""The grain motors against openMotor, the ground truth (github.com/reilleya/openMotor, commit
0ff1670, read from its motorlib/ and test/ folders).

Fixtures: tests/data/motors/openmotor/*.ric re-create the parameters of openMotor's test motors
(each file names its source). Three kinds of truth:

- ASSERTED: the numbers openMotor's regression tests assert (test/data/.../test.yaml: burn time,
  average thrust, Isp, propellant mass), and its unit tests (test/unit/*.py). The total impulse
  is not asserted directly; openMotor's fixed step makes it exactly average thrust × (burn time
  + step) (its impulse is Σ F_i Δt over the steps, its average thrust the mean of the same
  forces with the F = 0 of t = 0), so that is the asserted impulse used here.
- OPENMOTOR_FINE: openMotor's own motorlib run by us on the same files at its smallest allowed
  step, 1e-4 s (measured, not asserted by openMotor): its converged answer.
- `simulate_fixed_step` reproduces openMotor's scheme step for step; `simulate` is the ODE in
  web distance, the limit of that scheme as the step goes to 0.

Tolerances: 0.5 % against the asserted numbers (the brief's figure; the fixed-step scheme
meets it to the rounding of the asserted digits); 1e-4 between the ODE and openMotor at 1e-4 s
(openMotor's step error there, ~Δt/T, is below that).
"""

import math

import numpy as np
import pytest

from ascent_jax.model import motors as M

DATA = __import__("pathlib").Path(__file__).parent / "data" / "motors" / "openmotor"

# name: (asserted burn time s, average thrust N, Isp s, propellant kg; file's step s).
# From test/data/regression/<name>/test.yaml (version 0.4.0 regression data) and, for o3100
# and o3800, test/data/real/<name>/test.yaml's `regression` entry.
ASSERTED = {
    "simple": (4.59, 1065.0, 231.0, 2.1718, 0.03),
    "tiny": (1.5, 45.567, 201.563, 0.035, 0.01),
    "endburner": (7.29, 217.0, 205.149, 0.7925, 0.03),
    "tabular": (1.71, 387.0, 119.342, 0.5756, 0.03),
    "nozzleErosion": (5.13, 2132.0, 229.409, 4.8929, 0.03),
    "nozzleSlag": (3.57, 309.0, 210.987, 0.5393, 0.03),
    "o3100": (9.66, 3227.0, 205.149, 15.545, 0.03),
    "o3800": (7.89, 4203.0, 218.392, 15.545, 0.03),
}

# name: (burn time s, impulse N s, peak pressure Pa) of openMotor 0.6.0 (commit 0ff1670)
# motorlib run on the same .ric with config timestep = 1e-4 s (measured for these tests).
OPENMOTOR_FINE = {
    "simple": (4.5659000000026975, 4927.0552346473805, 5560201.187275853),
    "tiny": (1.4898999999998523, 68.76967590620475, 5699046.454640762),
    "endburner": (7.279399999996373, 1598.1029921823847, 5183110.728315277),
    "tabular": (1.7065999999998285, 682.2140340564914, 4889952.670566578),
    "nozzleErosion": (5.1065000000014376, 11011.517696418607, 4822919.222381245),
    "nozzleSlag": (3.5497000000030665, 1119.3869915432977, 8861113.788342467),
    "o3100": (9.648099999990853, 31323.450274789724, 3125977.311048914),
    "o3800": (7.862799999995014, 33304.74021276936, 5340890.534341753),
}

# openMotor's other regression and test motors are out of scope: moon, inhibited (Finocyl), c,
# d, x, custom, star, n2950 (Finocyl) and p9100 (a Finocyl among its BATES) regress on a
# fast-marching pixel map, which ascent_jax does not model; rodtube has a second web inside one
# grain, not implemented. Loading one is refused with the grain type named (test below).


def rel(a, b):
    return abs(float(a) - float(b)) / abs(float(b))


@pytest.fixture(scope="module")
def motors():
    return {name: M.load_ric(DATA / f"{name}.ric") for name in ASSERTED}


@pytest.mark.parametrize("name", list(ASSERTED))
def test_fixed_step_scheme_matches_openmotors_asserted_results(motors, name):
    burn, thrust, isp, mass, step = ASSERTED[name]
    motor = motors[name]
    assert float(motor.timestep_s) == step
    res = motor.simulate_fixed_step()
    assert bool(res.ok)
    assert rel(res.burn_time_s, burn) < 5e-3
    assert rel(res.total_impulse_Ns, thrust * (burn + step)) < 5e-3
    assert rel(res.isp_s, isp) < 5e-3
    # The propellant mass is asserted to 2-5 digits (tiny: 0.035): half a unit of the last.
    digits = len(repr(mass).split(".")[1])
    assert abs(float(res.propellant_kg) - mass) <= max(5e-3 * mass, 0.5 * 10.0 ** -digits)
    # openMotor's average thrust: the mean of its recorded forces, t = 0's zero included.
    assert rel(np.mean(np.asarray(res.thrust_N)), thrust) < 5e-3


@pytest.mark.parametrize("name", list(ASSERTED))
def test_ode_in_web_distance_matches_openmotor_within_its_step_error(motors, name):
    """The ODE is openMotor's model without its time step. Against the asserted numbers
    (at openMotor's 0.01-0.03 s step) it differs by openMotor's own step error: up to 0.67 % in
    burn time (tiny: one 0.01 s step of 1.5 s) and 1.3 % in impulse (tabular), measured by
    running openMotor at 1e-4 s; hence 1.5 % here, and 1e-4 against that converged run."""
    burn, thrust, _, _, step = ASSERTED[name]
    res = motors[name].simulate()
    assert bool(res.ok)
    assert rel(res.burn_time_s, burn) < 1.5e-2
    assert rel(res.total_impulse_Ns, thrust * (burn + step)) < 1.5e-2
    fine_burn, fine_impulse, fine_peak = OPENMOTOR_FINE[name]
    assert rel(res.burn_time_s, fine_burn) < 1e-4
    assert rel(res.total_impulse_Ns, fine_impulse) < 1e-4
    assert rel(res.peak_pressure_Pa, fine_peak) < 1e-4


def test_unknown_grain_type_is_refused_naming_it():
    text = (DATA / "simple.ric").read_text().replace("type: BATES", "type: Finocyl", 1)
    with pytest.raises(M.MotorFileError, match="Finocyl"):
        M.parse_ric(text, "finocyl.ric")


# openMotor's unit tests (test/unit/motor.py, nozzle.py), same inputs, same tolerances
# (unittest assertAlmostEqual: `places` decimal places).

def test_kn_of_openmotors_unit_test():
    grain = M.BatesGrain(0.083058, 0.1397, 0.05)
    throat_area = math.pi / 4 * 0.01428 ** 2
    for w, kn in [(0.0, 180), (0.0025, 183), (0.005, 185)]:
        assert round(float(grain.burn_area(w)) / throat_area) == kn


def test_chamber_pressure_of_openmotors_unit_test():
    grain = M.BatesGrain(0.083058, 0.1397, 0.05)
    kn = float(grain.burn_area(0.0)) / (math.pi / 4 * 0.01428 ** 2)
    knsu = M.Propellant(1890, a=0.000101, n=0.319, k=1.133, T_K=1720, M_gmol=41.98)
    assert abs(float(M.chamber_pressure(knsu, kn)) - 4050196) < 0.5  # places=0


@pytest.mark.parametrize("throat, exit_, k, pc, pe", [
    (0.1, 0.2, 1.25, 5e6, 197579.76030584713), (0.1, 0.3, 1.25, 5e6, 63174.14300487552),
    (0.1, 0.3, 1.2, 5e6, 72087.22454540983), (0.1, 0.3, 1.2, 6e6, 86504.66945449157)])
def test_exit_pressure_of_openmotors_unit_test(throat, exit_, k, pc, pe):
    ratio = M.exit_pressure_ratio(k, (exit_ / throat) ** 2)
    assert abs(float(ratio) * pc - pe) < 5e-8  # places=7


def test_pressure_ratio_of_openmotors_unit_test():
    # eRatioFromPRatio(1.15, 0.0156) = 0.10650602 (A*/A, 8 decimals): the inverse here.
    assert rel(M.exit_pressure_ratio(1.15, 1 / 0.10650602), 0.0156) < 1e-6
