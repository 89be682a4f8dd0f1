"""The reach criterion as a setting (docs/model.md, "Target orbit")."""

import numpy as np
import pytest

import ascent_jax as aj


def test_criterion_is_a_setting(tmp_path):
    """[target] ra_tol_km, rp_min_km, inclination_tol_deg: the target's criterion, what
    `reached` judges by and what a result states."""
    path = tmp_path / "t.toml"
    path.write_text("[target]\nra_tol_km = 5.0\nrp_min_km = 6470.0\ninclination_deg = 10.0\n"
                    "inclination_tol_deg = 0.5\n")
    target = aj.io.load_config(path).target
    assert target.criterion() == {"status": "ok", "ra_tol_km": 5.0, "rp_min_km": 6470.0,
                                  "inclination_tol_deg": 0.5}
    ra = float(target.ra_km) + np.array([4.9, 5.1, 0.0, 0.0])
    rp = np.array([6471.0, 6471.0, 6469.0, 6471.0])
    inc = np.deg2rad([10.4, 10.4, 10.0, 10.6])
    np.testing.assert_array_equal(aj.reached(np.zeros(4, int), rp, ra, target,
                                             inclination_rad=inc),
                                  [True, False, False, False])
    # the defaults are the criterion as it was
    assert aj.TARGET.criterion() == {"status": "ok", "ra_tol_km": 1.0, "rp_min_km": 6477.0}
    with pytest.raises(ValueError, match="ra_tol_km"):
        aj.OrbitTarget(6478.14, 6578.14, ra_tol_km=0.0)
    bad = tmp_path / "bad.toml"
    bad.write_text("[target]\nrp_min_km = 6000.0\n")
    with pytest.raises(ValueError, match="rp_min_km"):
        aj.io.load_config(bad)
