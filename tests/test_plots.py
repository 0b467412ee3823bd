"""Figures: what a reviewer checks, asserted on the matplotlib objects.

Reference values: the exact boundary ν = 1.1767434 of Fig. 6(b) (docs/verified.md); the
Fig. 9 scenarios with no stable ν (no LTR and ρ = 1 with δA = 0.15, δB = -0.15, docs/verified.md);
the boundary curve 1/ν_x + 1/ν_y = s_b is checked against the closed form in the test.
"""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import yaml  # noqa: E402
from conftest import CONFIGS  # noqa: E402

from ocmsweep.config.spec import ResolvedAxis, load_config  # noqa: E402
from ocmsweep.plots.common import log_edges, save_figure  # noqa: E402
from ocmsweep.plots.delay import delay_figure  # noqa: E402
from ocmsweep.plots.flutter import flutter_figure  # noqa: E402
from ocmsweep.plots.region import ltr_trend_figure, region_figures  # noqa: E402
from ocmsweep.plots.simulation import case_figure, case_title, cases_figure, transient_figure  # noqa: E402,E501
from ocmsweep.sweeps.delay import run_delay  # noqa: E402
from ocmsweep.sweeps.flutter import AircraftFlutterResult, WingFlutterResult  # noqa: E402
from ocmsweep.sweeps.region import run_region  # noqa: E402


def _cfg(tmp_path, stem, num=21, **sweep):
    d = yaml.safe_load((CONFIGS / f"{stem}.yaml").read_text())
    d["sweep"]["nu_x"]["num"] = d["sweep"]["nu_y"]["num"] = num
    d["sweep"].update(sweep)
    p = tmp_path / f"{stem}.yaml"
    p.write_text(yaml.safe_dump(d))
    return load_config(p)


def _texts(fig):
    out = [t.get_text() for t in fig.texts]
    for ax in fig.axes:
        out += [t.get_text() for t in ax.texts] + [ax.get_title()]
        leg = ax.get_legend()
        if leg:
            out += [t.get_text() for t in leg.get_texts()]
    for leg in fig.legends:
        out += [t.get_text() for t in leg.get_texts()]
    return out


@pytest.fixture(scope="module")
def fig6b(tmp_path_factory):
    return run_region(_cfg(tmp_path_factory.mktemp("r"), "two_state"), jobs=1)


@pytest.fixture(scope="module")
def ltr(tmp_path_factory):
    return run_region(_cfg(tmp_path_factory.mktemp("l"), "two_state_ltr"), jobs=1)


def test_region_boundary_drawn_exactly_over_the_whole_axis(fig6b):
    (fig,) = region_figures(fig6b)
    ax = fig.axes[0]
    sc = fig6b.scenarios[0]
    s_b = sc.s_boundaries[0]
    curves = [ln for ln in ax.get_lines() if ln.get_color() == "k" and ln.get_linestyle() == "-"]
    assert len(curves) == 1
    x, y = (np.asarray(v, dtype=float) for v in curves[0].get_data())
    np.testing.assert_allclose(1 / x + 1 / y, s_b, rtol=1e-12)        # on the closed form
    lo, hi = fig6b.nu_y.values.min(), fig6b.nu_y.values.max()
    assert y.max() >= hi and x.max() >= fig6b.nu_x.values.max()      # reaches both edges
    assert y.min() <= 1.0 / s_b * 1.05                                # the flat branch too
    # the critical ν is labelled (1.1767434, docs/verified.md) on a box, off the curve
    label = [t for t in ax.texts if "1.177" in t.get_text()]
    assert label and label[0].get_bbox_patch() is not None
    assert label[0].xy == pytest.approx((sc.nu_critical[0],) * 2)
    dx, dy = label[0].get_position()            # offset [points] along the diagonal,
    assert dx == dy != 0                          # across the curve (slope -1 there)
    # one legend saying which shade is stable; the common ||L||_2 is in the title only
    texts = _texts(fig)
    assert any("stable" in t and "Hurwitz" in t for t in texts)
    assert "L\\|_2" in fig._suptitle.get_text() and "L\\|_2" not in ax.get_title()
    assert ax.get_xlabel() == r"$\nu_x$"
    plt.close(fig)


def test_region_pages_instead_of_dropping(tmp_path):
    cfg = _cfg(tmp_path, "two_state_fig7", num=5)
    res = run_region(cfg, jobs=1)
    figs = region_figures(res)
    n_panels = sum(sum(ax.get_visible() for ax in f.axes) for f in figs)
    assert len(res.scenarios) == 21 and len(figs) == 2 and n_panels == 21
    assert "page 2 of 2" in figs[1]._suptitle.get_text()
    for f in figs:
        plt.close(f)


def test_ltr_blank_panels_say_no_stable_nu_and_trend_markers_visible(ltr):
    (fig,) = region_figures(ltr)
    notes = [[t.get_text() for t in ax.texts] for ax in fig.axes if ax.get_visible()]
    assert notes[0] == [r"no stable $\nu$"] and notes[1] == [r"no stable $\nu$"]   # no LTR, ρ=1
    assert notes[-1] == [r"stable for every $\nu$"]                               # ρ = 1e-3
    plt.close(fig)
    trend = ltr_trend_figure(ltr)
    top, bottom = trend.axes[:2]
    # the "stable for every ν" marker and the ||L||_2 markers are on different panels
    tri = [ln for ln in top.get_lines() if ln.get_marker() == "^"]
    sq = [ln for ln in bottom.get_lines() if ln.get_marker() == "s"]
    assert tri and sq and not [ln for ln in top.get_lines() if ln.get_marker() == "s"]
    plt.close(trend)


def test_delay_figure_has_omega_panel_and_no_marker_per_point(tmp_path):
    cfg = _cfg(tmp_path, "two_state", num=41)
    res = run_delay(cfg, jobs=1)
    fig = delay_figure(res)
    ax, axw = fig.axes[:2]
    assert "crossing frequency" in axw.get_ylabel()
    assert not [ln for ln in ax.get_lines() if ln.get_marker() == "x"]    # bars, not 100 ×
    zero = res.scenarios[0].status == "unstable_at_zero"
    assert zero.any()
    bars = [ln for ln in ax.get_lines() if ln.get_linewidth() == 3]
    assert len(bars) == 1                         # one contiguous ν range unstable at τ = 0
    assert fig._suptitle.get_text().count("\n") == 1                     # wrapped, not clipped
    plt.close(fig)


def test_flutter_styles_distinct_and_goland_divergence(tmp_path):
    M, h = np.linspace(0.6, 0.9, 7), np.array([1e4, 2e4, 3e4])
    growth = np.stack([np.add.outer(M - 0.8, 0 * h)] * 2)
    res = AircraftFlutterResult("t", "", ResolvedAxis("mach", M, "1", "Mach"),
                                ResolvedAxis("altitude_ft", h, "ft", "altitude"),
                                ResolvedAxis("n_modes", np.array([10, 20]), "1", "modes"),
                                0.8, growth, np.full((2, 3), 0.8), np.full((2, 3), 39.0))
    fig = flutter_figure(res)
    lines = [ln for ln in fig.axes[0].get_lines() if len(ln.get_xdata()) == 3]
    styles = {(ln.get_color(), ln.get_linestyle(), ln.get_linewidth()) for ln in lines}
    assert len(lines) == 2 and len(styles) == 2
    plt.close(fig)
    U = np.linspace(50, 200, 16)
    wing = WingFlutterResult("w", "", 1.0, ResolvedAxis("speed", U, "m/s", "speed"), U - 137,
                             137.0, 70.0, 180.0)
    fig = flutter_figure(wing)
    assert any("divergence" in t and "180" in t for t in _texts(fig))
    plt.close(fig)


@pytest.fixture(scope="module")
def sims(tmp_path_factory):
    from ocmsweep.sweeps.simulation import resolve_cases, run_cases

    d = yaml.safe_load((CONFIGS / "two_state_sim.yaml").read_text())
    d["simulation"]["defaults"]["t_final"] = 8.0           # the perturbed baseline leaves 3x range at ~5 s
    keep = {"baseline_unperturbed", "baseline_perturbed", "baseline_perturbed_ltr", "mrac"}
    d["simulation"]["cases"] = [c for c in d["simulation"]["cases"] if c["name"] in keep]
    p = tmp_path_factory.mktemp("s") / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    runs = resolve_cases(load_config(p), base_dir=p.parent)
    return runs, run_cases(runs)


def test_baseline_case_has_no_gains_panel_and_says_so(sims):
    runs, results = sims
    by = {r.name: (r, s) for r, s in zip(runs, results)}
    fig = case_figure(*by["baseline_perturbed_ltr"])
    assert len(fig.axes) == 2
    title = fig._suptitle.get_text()
    assert "baseline LQG" in title and r"$\rho$ = 0.0001" in title and "nu_x=0" not in title
    plt.close(fig)
    assert "MRAC" in case_title(by["mrac"][0])
    fig = case_figure(*by["mrac"])
    assert len(fig.axes) == 3
    plt.close(fig)


def test_grouping_figure_clips_growing_case(sims):
    runs, results = sims
    fig = cases_figure("two_state_sim", runs, results,
                       select=["baseline_unperturbed", "baseline_perturbed"], title="Fig. 3")
    assert len(fig.axes) == 2                      # only baselines: no gains panel
    ax = fig.axes[0]
    top = ax.get_ylim()[1]
    for ln in ax.get_lines():
        assert np.nanmax(np.abs(ln.get_ydata())) <= top * 1.0001
    assert any("leaves the plotted range" in t for t in _texts(fig))
    assert fig.legends and not ax.get_legend()     # legend off the data
    with pytest.raises(KeyError):
        cases_figure("x", runs, results, select=["nope"])
    plt.close(fig)


def test_transient_masks_diverged(tmp_path):
    from ocmsweep.sweeps.simulation import TransientResult

    shape = (1, 2, 3)
    div = np.zeros(shape)
    div[0, 1, 2] = 1
    metrics = {k: np.full(shape, 2.0) for k in ("peak_abs_u", "peak_abs_y", "settling_time",
                                               "control_activity", "final_gain_norm",
                                               "growth_rate")}
    metrics["peak_abs_u"][0, 1, 2] = 1e24                # a diverged run's value
    metrics["peak_abs_u"][0, 0, 0] = 1.0
    metrics["diverged"] = div
    res = TransientResult("t", "", np.array([0.0]), np.array([0.1, 1.0]),
                          np.array([0.0, 0.1, 1.0]), metrics, 0.05, 10.0, 1, {})
    fig = transient_figure(res)
    im = fig.axes[0].get_images()[0]
    assert im.get_array().mask[1, 2] and im.norm.vmax == 2.0        # 1e24 not on the scale
    assert any("diverged" in t and "masked" in t for t in _texts(fig))
    save_figure(fig, tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 5000


def test_log_edges_are_geometric_midpoints():
    e = log_edges([1e-3, 1e0, 1e3])
    assert e[1] == pytest.approx(np.sqrt(1e-3 * 1e0)) and e[0] == pytest.approx(1e-3 / np.sqrt(1e3))
