"""Figures: every plotting function writes a PNG, burns are found, and no figure text cites the
internal model notes (users read docs/model.md)."""

import io
import re

import matplotlib.pyplot as plt
import numpy as np
import pytest

import ascent_jax as aj
import ascent_jax.plotting as figs
from ascent_jax.plotting._thrust import burns

PNG = b"\x89PNG"
INTERNAL = re.compile(r"SPEC|§|issue\s*#", re.IGNORECASE)


@pytest.fixture(scope="module")
def flights():
    veh = aj.Vehicle.from_shares(warn=False)
    return {label: aj.fly(aj.Design.from_catalogue(aj.STUDY_PICKS, c), veh, n_save=64)
            for label, c in (("no coast", 0.0), ("coast 270 s", 270.0))}


@pytest.fixture(autouse=True)
def no_internal_citations(monkeypatch):
    """Every text drawn on a saved figure is free of internal citations."""
    seen = []
    original = figs._style.save

    def checked(fig, path):
        for text in fig.findobj(match=lambda a: hasattr(a, "get_text")):
            seen.append(text.get_text())
        return original(fig, path)

    for mod in (figs._style, figs._sweep, figs._design, figs._reference, figs._thrust):
        monkeypatch.setattr(mod, "save", checked)
    yield
    bad = [t for t in seen if INTERNAL.search(t)]
    assert not bad, bad
    assert not plt.get_fignums(), "a figure was left open"


def _png():
    return io.BytesIO()


def test_burns_separate_back_to_back_stages(flights):
    tr = flights["no coast"].trajectory.flat()
    b = burns(tr.t_s, tr.thrust_kN)
    assert len(b) == 3
    phase_end = np.asarray(flights["no coast"].phase_end_t_s)
    np.testing.assert_allclose([x[1] for x in b], phase_end[[0, 2, 4]], rtol=1e-12)
    np.testing.assert_allclose([x[0] for x in b], [0.0, *phase_end[[1, 3]]], rtol=1e-12)
    assert b[1][2] == pytest.approx(1411.9, abs=0.1)  # 2B


def test_burns_of_a_flight_cut_by_impact():
    t = np.array([0.0, 4.5, 4.5, 4.5])
    assert burns(t, np.array([150.0, 0.0, 0.0, 0.0])) == [(0.0, 4.5, 150.0)]
    assert burns(t, np.zeros(4)) == []


def test_design_figures(flights):
    for fn in (figs.plot_altitude_downrange, figs.plot_thrust_time):
        fh = _png()
        fn(flights, fh, title="a title")
        assert fh.getvalue().startswith(PNG)
    fh = _png()
    figs.plot_objective_history({"a": [10.0, 1.0, 0.1]}, fh)
    assert fh.getvalue().startswith(PNG)


def test_sweep_figures(flights):
    curves, thrust = {}, {}
    for label, f in flights.items():
        tr = f.trajectory.flat()
        curves[label] = (np.asarray(tr.state.x_km), np.asarray(tr.state.altitude_km))
        thrust[label] = (np.asarray(tr.t_s), np.asarray(tr.thrust_kN))
    ref = (np.linspace(0.0, 2500.0, 50), 200.0 * (1.0 - np.exp(-np.linspace(0.0, 5.0, 50))))
    calls = [
        lambda fh: figs.stage_trajectories(curves, 2, fh, picked="no coast", reference=ref,
                                           distances={"no coast": 1000.0,
                                                      "coast 270 s": float("inf")},
                                           burnouts={"no coast": (10.0, 20.0)},
                                           notes={"coast 270 s": "impact at t = 4.5 s"}),
        lambda fh: figs.thrust_profiles(thrust, 2, fh, picked="no coast"),
        lambda fh: figs.with_and_without_coast(curves, fh, kind="trajectory", reference=ref),
        lambda fh: figs.with_and_without_coast(thrust, fh, kind="thrust"),
        lambda fh: figs.perigee_apogee_vs_coast(np.arange(3.0), np.full(3, 3000.0),
                                                np.full(3, 7000.0), fh,
                                                study=([0.0], [722.0], [7087.0]),
                                                best=(1.0, 3000.0), study_best=(2.0, 3593.0)),
    ]
    for call in calls:
        fh = _png()
        call(fh)
        assert fh.getvalue().startswith(PNG)


def test_gamma0_figure_marks_the_crossing():
    tf = np.array([300.0, 350.0, 400.0])
    g0 = np.array([62.3, 71.3, 81.0])
    assert figs._reference._crossing(tf, g0, 70.1) == pytest.approx(350.0 - 50.0 * 1.2 / 9.0)
    assert figs._reference._crossing(tf, g0, 95.0) is None
    fh = _png()
    figs.gamma0_vs_tf(tf, g0, fh, target_deg=70.1, used=(555.0, 88.92), study=(555.0, 70.1))
    assert fh.getvalue().startswith(PNG)


def _captured(monkeypatch, module):
    """The figures `module` saves, kept open for inspection (closed afterwards)."""
    figures = []

    def keep(fig, path):
        figures.append(fig)
        fig.savefig(path, format="png")
        return "captured"

    monkeypatch.setattr(module, "save", keep)
    return figures


def test_fan_legend_lists_only_what_is_plotted(monkeypatch):
    from types import SimpleNamespace

    figures = _captured(monkeypatch, figs._dispersion)
    x = np.linspace(0.0, 500.0, 9)
    state = SimpleNamespace(x_km=np.stack([x, x]), r_km=aj.R_EARTH_KM + np.stack([x, 0.5 * x]))
    flights = SimpleNamespace(trajectory=SimpleNamespace(flat=lambda: SimpleNamespace(
        state=state)))
    labels = []
    for inserted in ([False, False], [True, False]):
        figs.plot_fan(flights, np.array(inserted), _png(), target=aj.TARGET)
        labels.append([t.get_text() for t in figures[-1].axes[0].get_legend().get_texts()])
    plt.close("all")
    assert not any(t.startswith("inserted") for t in labels[0]), labels[0]
    assert "missed (2)" in labels[0]
    assert "inserted (1)" in labels[1] and "missed (1)" in labels[1]


def test_apsis_histograms_span_the_bulk_of_the_samples(monkeypatch):
    """A few nearly degenerate orbits (rp near 0) do not stretch the rp axis to 0-7,000 km."""
    from types import SimpleNamespace

    figures = _captured(monkeypatch, figs._dispersion)
    rng = np.random.default_rng(0)
    rp = np.concatenate([6400.0 + 60.0 * rng.standard_normal(4000), [0.1, 300.0, 1500.0]])
    ra = 6620.0 + 50.0 * np.abs(rng.standard_normal(rp.size))
    result = SimpleNamespace(flight=SimpleNamespace(orbit=SimpleNamespace(rp_km=rp, ra_km=ra)),
                             target=aj.TARGET, n=rp.size)
    figs.plot_apsis_histograms(result, _png())
    lo, hi = figures[-1].axes[0].get_xlim()
    title = figures[-1].texts[0].get_text() if figures[-1].texts else \
        figures[-1]._suptitle.get_text()
    plt.close("all")
    assert 5800.0 < lo < rp[:4000].min() and rp[:4000].max() <= hi < 6700.0
    assert "3 in rp" in title


def test_calibration_residuals_have_whole_observation_ticks(monkeypatch):
    from types import SimpleNamespace

    figures = _captured(monkeypatch, figs._calibration)
    n = 5
    values = np.full((n, 4), np.nan)
    values[:, 1] = 6500.0
    obs = SimpleNamespace(n=n, values=values)
    res = SimpleNamespace(start_residuals=np.where(np.isfinite(values), 30.0, np.nan),
                          residuals=np.where(np.isfinite(values), 0.5, np.nan),
                          chi2_per_dof=0.3, dof=4, status="converged", conditions=())
    figs.plot_calibration_residuals(res, obs, _png(), title="t")
    figures[-1].canvas.draw()
    ticks = [t for t in figures[-1].axes[0].get_xticks() if -0.5 <= t <= n - 0.5]
    plt.close("all")
    assert ticks and all(float(t).is_integer() for t in ticks), ticks


def test_altitude_legend_sits_below_the_panels(monkeypatch):
    """The legend is the figure's, below the panels: on a panel it covered the catalogue
    start's trajectory end (top right of study_b_altitude.png)."""
    from types import SimpleNamespace

    figures = _captured(monkeypatch, figs._design)

    def flight(peak):
        x = np.linspace(0.0, 3000.0, 50)
        tr = SimpleNamespace(t_s=x / 5.0, thrust_kN=np.zeros(50), state=SimpleNamespace(
            x_km=x, r_km=aj.R_EARTH_KM + peak * np.sin(np.pi * x / 6000.0)))
        return SimpleNamespace(trajectory=SimpleNamespace(flat=lambda: tr))

    figs.plot_altitude_downrange({"start": flight(1800.0), "optimised": flight(190.0)}, _png(),
                                 title="t")
    fig = figures[-1]
    assert all(ax.get_legend() is None for ax in fig.axes) and len(fig.legends) == 1
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    plt.close("all")
    assert labels[:2] == ["start", "optimised"]


def test_loads_beyond_the_axes_give_their_peak_in_the_legend(monkeypatch, flights):
    figures = _captured(monkeypatch, figs._loads)
    f = flights["coast 270 s"]   # the study's flight: about 405 kPa and 400 g0
    figs.plot_loads({"study": f}, _png(), max_q_kPa=150.0, max_axial_g=15.0)
    fig = figures[-1]
    texts = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes]
    plt.close("all")
    peak_q = float(np.max(np.asarray(f.trajectory.q_kPa)))
    assert texts[0][0] == f"study: peak {peak_q:.4g} kPa, off scale"
    assert texts[1][0].startswith("study: peak ") and texts[1][0].endswith(" g0, off scale")
    assert fig.axes[0].get_ylim() == (0.0, 375.0) and fig.axes[1].get_ylim()[1] == 37.5
