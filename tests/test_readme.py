"""The README's short tour runs as written, and prints what the README says of it."""

import re
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _tour() -> str:
    """The first Python block under the README's "A short tour" heading (its subsections
    have blocks of their own)."""
    text = README.read_text(encoding="utf-8")
    section = text.split("## A short tour", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks, "the tour has a Python block"
    return blocks[0]


@pytest.mark.slow
def test_the_tour_runs_and_prints_what_the_readme_says(capsys):
    namespace = {}
    exec(compile(_tour(), str(README) + ":tour", "exec"), namespace)
    out = capsys.readouterr().out.splitlines()
    flight, mc = namespace["flight"], namespace["mc"]
    # "this 1D+2B+3C flight, coast 214 s, ends on an ellipse of periapsis radius 3,342 km"
    # (the fly command beside it is the same flight; test_cli checks the 878 km without coast)
    assert out[0].split()[0] == "ok"
    assert round(float(flight.orbit.rp_km)) == 3342
    assert "periapsis radius 3,342 km" in README.read_text(encoding="utf-8")
    # The gradient prints one finite entry per coast; the batch one status per payload.
    assert np.all(np.isfinite(np.asarray(namespace["d_rp"].coast_s)))
    assert len(namespace["flights"].status) == 3
    # A probability with its Wilson interval around it.
    low, high = mc.interval
    assert 0.0 <= low <= mc.probability <= high <= 1.0
    # 7.75439 km/s horizontal at 200 km altitude: the apoapsis of the target orbit, whose
    # periapsis it gives to the 6 digits of that speed.
    elements, target = namespace["elements"], namespace["aj"].TARGET
    assert float(elements.ra_km) == pytest.approx(float(target.ra_km), abs=1e-9)
    assert float(elements.rp_km) == pytest.approx(float(target.rp_km), abs=0.01)
