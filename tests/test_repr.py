"""Results print with their numbers, not with equinox's dtype[shape] placeholders."""

import jax.numpy as jnp
import numpy as np

import ascent_jax as aj


def test_orbital_elements_print_their_values():
    o = aj.orbital_elements(jnp.asarray(6578.14), jnp.asarray(7.75439), jnp.asarray(0.0))
    text = repr(o)
    assert "f64[]" not in text
    assert f"a_km={float(o.a_km):.7g}" in text
    assert f"rp_km={float(o.rp_km):.7g}" in text
    assert "conic=0 (ellipse)" in text


def test_flight_prints_status_name_and_nested_numbers():
    flight = aj.fly(aj.Design.from_catalogue(["1D", "2B", "3C"]),
                    aj.Vehicle.from_shares(warn=False))
    text = repr(flight)
    assert "status=0 (ok)" in text
    assert f"ra_km={float(flight.orbit.ra_km):.7g}" in text
    assert "f64[" not in text


def test_long_arrays_print_shape_and_range():
    o = aj.orbital_elements(jnp.linspace(6578.0, 6600.0, 20), jnp.full(20, 7.75),
                            jnp.zeros(20))
    text = repr(o)
    lo, hi = float(np.min(o.ra_km)), float(np.max(o.ra_km))
    assert f"ra_km=f8[20] in [{lo:.4g}, {hi:.4g}]" in text
    # A batch of conic codes has no single name: the numbers alone.
    assert "conic=i4[20] in [0, 0]" in text


def test_progress_bar_closes_at_its_real_end():
    """A loop that stops after 19 of 300 allowed steps ends its bar at 19/19, not 19/300."""
    import io

    from tqdm import tqdm

    from ascent_jax._util import close_at_end

    out = io.StringIO()
    bar = tqdm(total=300, desc="study a", file=out, ascii=True)
    bar.update(19)
    close_at_end(bar, "stop tolerance")
    last = out.getvalue().replace("\r", "\n").strip().splitlines()[-1]
    assert "19/19" in last and "/300" not in last and "stop tolerance" in last
    close_at_end(None)  # no bar (progress off): nothing to do
