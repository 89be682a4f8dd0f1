"""Stage-by-stage selection (SPEC §8) against a synthetic reference with a known answer."""

import numpy as np
import pytest

import ascent_jax as aj
from ascent_jax.reference import select_motors, trajectory_distance

CANDIDATES = dict(stage1=["1A", "1D", "1E"], stage2=["2B", "2F", "2H"], stage3=["3C", "3F"])


def _reference(codes, n_save=40):
    f = aj.fly(aj.Design.from_catalogue(codes), aj.Vehicle.from_shares(warn=False),
               rtol=1e-12, atol=1e-12, n_save=n_save)
    tr = f.trajectory.flat()
    return np.asarray(tr.state.x_km), np.asarray(tr.state.altitude_km)


@pytest.mark.parametrize("truth", [("1E", "2H", "3F"),
                                   pytest.param(("1D", "2B", "3C"), marks=pytest.mark.slow)])
def test_selection_returns_known_combination(truth):
    x, h = _reference(truth)
    # The baseline differs from the truth in every stage the truth allows, so each stage step
    # has to find its motor rather than keep the baseline.
    baseline = ("1D", "2F", "3C") if truth[0] == "1E" else ("1E", "2H", "3F")
    r = select_motors(x, h, baseline=baseline, **CANDIDATES)
    assert r.best_overall == truth
    assert r.best_overall_distance < 0.1
    assert r.picks[1:] == truth[1:] or r.picks == truth
    assert np.isinf(r.stage_distances[1]["1A"])  # strikes the ground: excluded


def test_distance_metric():
    x = np.linspace(0, 100, 11)
    h = np.linspace(0, 50, 11)
    assert trajectory_distance(x, h, x, h) == 0.0
    assert trajectory_distance(x, h, x, h + 2.0) == pytest.approx(2.0)
    # Only samples at or beyond x_start count.
    h2 = np.where(x < 50, h + 10.0, h)
    assert trajectory_distance(x, h, x, h2, x_start_km=50.0) == 0.0
    # A flight that turns back in downrange does not qualify.
    assert np.isinf(trajectory_distance(x, h, x[::-1], h))
