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
from ocmsweep.plots.region import ltr_trend_figure, max_nu_vs_norm_figure, region_figures  # noqa: E402,E501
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


def test_region_pages_instead_of_dropping(tmp_path):
    cfg = _cfg(tmp_path, "two_state_fig7", num=5)
    res = run_region(cfg, jobs=1)
    figs = region_figures(res)
    n_panels = sum(sum(ax.get_visible() for ax in f.axes) for f in figs)
    assert len(res.scenarios) == 21 and len(figs) == 2 and n_panels == 21
    assert "page 2 of 2" in figs[1]._suptitle.get_text()


def _strip(fig):
    """The marker strip of Figs. 7/9: the axes whose y tick labels are words."""
    strips = [ax for ax in fig.axes if any("stable" in t.get_text() for t in ax.get_yticklabels())]
    assert len(strips) == 1
    return strips[0]


def test_ltr_blank_panels_say_no_stable_nu_and_trend_markers_visible(ltr):
    (fig,) = region_figures(ltr)
    notes = [[t.get_text() for t in ax.texts] for ax in fig.axes]
    assert notes[0] == ["no stable ν"] and notes[1] == ["no stable ν"]   # no LTR, ρ = 1
    assert notes[-1] == ["stable for every ν"]                          # ρ = 1e-3
    trend = ltr_trend_figure(ltr)
    top, bottom = trend.axes[:2]
    strip = _strip(trend)
    # the ▲ / × markers are not on the value axes (they would read as values on the log
    # axis): they sit in a strip with one labelled row each and no numeric y scale
    assert not [ln for ln in top.get_lines() if ln.get_marker() in ("^", "x", "v")]
    rows = [t.get_text() for t in strip.get_yticklabels()]
    assert rows == [r"stable for every $\nu$", r"no stable $\nu$"]
    rho = np.asarray(ltr.extra_axes[0].values, dtype=float)
    nu = np.array([sc.max_stable_nu for sc in ltr.scenarios])
    marks = {ln.get_marker(): np.sort(ln.get_xdata()) for ln in strip.get_lines()}
    # docs/verified.md: ρ = 1 has no stable ν (ρ = ∞, no LTR, is off the log axis), ρ = 1e-3
    # is stable for every ν
    np.testing.assert_array_equal(marks["x"], np.sort(rho[np.isfinite(rho) & np.isnan(nu)]))
    np.testing.assert_array_equal(marks["^"], [1e-3])
    np.testing.assert_array_equal(marks["x"], [1.0])
    assert strip.get_shared_x_axes().joined(strip, bottom)           # same ρ positions
    sq = [ln for ln in bottom.get_lines() if ln.get_marker() == "s"]
    assert sq and not [ln for ln in top.get_lines() if ln.get_marker() == "s"]


def test_fig7_unbounded_scenarios_marked_off_the_value_axis(tmp_path):
    res = run_region(_cfg(tmp_path, "two_state_fig7", num=5), jobs=1)
    fig = max_nu_vs_norm_figure(res)
    ax, strip = fig.axes[0], _strip(fig)
    nu = np.array([sc.max_stable_nu for sc in res.scenarios])
    norm = np.array([sc.model_difference_norm for sc in res.scenarios])
    assert np.isinf(nu).sum() >= 1                    # δB = 0 is stable for every ν
    (value_line,) = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    np.testing.assert_array_equal(value_line.get_ydata(), nu[np.isfinite(nu)])
    assert not [ln for ln in ax.get_lines() if ln.get_marker() in ("^", "x", "v")]
    (tri,) = strip.get_lines()
    np.testing.assert_array_equal(tri.get_xdata(), norm[np.isinf(nu)])
    assert [t.get_text() for t in strip.get_yticklabels()] == [r"stable for every $\nu$"]
    assert strip.get_yscale() == "linear" and ax.get_yscale() == "log"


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
    # its legend entry has the bar's colour and style
    leg = ax.get_legend()
    (entry,) = [h for h, t in zip(leg.legend_handles, leg.get_texts())
                if "unstable at" in t.get_text()]
    assert matplotlib.colors.same_color(entry.get_color(), bars[0].get_color())
    assert entry.get_linestyle() == bars[0].get_linestyle()
    assert fig._suptitle.get_text().count("\n") == 1                     # wrapped, not clipped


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
    U = np.linspace(50, 200, 16)
    wing = WingFlutterResult("w", "", 1.0, ResolvedAxis("speed", U, "m/s", "speed"), U - 137,
                             137.0, 70.0, 180.0)
    fig = flutter_figure(wing)
    assert any("divergence" in t and "180" in t for t in _texts(fig))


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
    assert "MRAC" in case_title(by["mrac"][0])
    fig = case_figure(*by["mrac"])
    assert len(fig.axes) == 3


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


# ---- every figure: not held by pyplot, legends inside the saved canvas -------------------

@pytest.fixture(scope="module")
def all_figures(fig6b, ltr, sims, tmp_path_factory):
    """Every plotting function of ocmsweep.plots and every study's ``.plot()``, on small
    inputs, as ``{name: figure}``; pyplot's figure list is checked after each call."""
    from types import SimpleNamespace as NS

    import ocmsweep as ocm
    from ocmsweep.plots.delta_boundary import delta_boundary_figure
    from ocmsweep.plots.suppression import (accel_comparison_figure, case_figure as sup_case,
                                            transient_map_figure)
    from ocmsweep.plots.tune import tune_figure
    from ocmsweep.config.spec import parse_config
    from ocmsweep.suppression.runs import TransientMap
    from ocmsweep.sweeps.delta_boundary import run_delta_boundary
    from ocmsweep.sweeps.simulation import TransientResult
    from ocmsweep.sweeps.tune import run_tune

    tmp = tmp_path_factory.mktemp("all")
    made = {}

    def keep(name, fig):
        assert plt.get_fignums() == [], f"{name} registered a figure with pyplot"
        made[name] = fig

    plt.close("all")
    two = {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]}
    for i, f in enumerate(region_figures(fig6b)):
        keep(f"region_figures[{i}]", f)
    keep("region_figures_ltr", region_figures(ltr)[0])
    fig7 = run_region(_cfg(tmp, "two_state_fig7", num=5), jobs=1)
    for i, f in enumerate(region_figures(fig7)):
        keep(f"region_figures_fig7[{i}]", f)
    keep("max_nu_vs_norm", max_nu_vs_norm_figure(fig7))
    keep("ltr_trend", ltr_trend_figure(ltr))
    one_d = run_region(parse_config({"name": "one_d", "model": two,
                                     "sweep": {"diagonal": True,
                                               "nu_x": {"log": [1e-3, 1e3], "num": 9},
                                               "delta_B": [-0.05, -0.15]}}), jobs=1)
    keep("region_1d", region_figures(one_d)[0])
    keep("delay", delay_figure(run_delay(_cfg(tmp, "two_state", num=21), jobs=1)))
    dcfg = parse_config({"name": "db", "model": two,
                         "plant": {"perturbation": {"delta_C": -0.05}},
                         "sweep": {"diagonal": True, "nu_x": [1.0],
                                   "delta_A": {"linear": [0, 0.2], "num": 5},
                                   "delta_B": {"linear": [-0.2, 0], "num": 5}},
                         "delta_boundary": {"nu": 1.0}})
    keep("delta_boundary", delta_boundary_figure(run_delta_boundary(dcfg, run_region(dcfg,
                                                                                    jobs=1))))
    M, h = np.linspace(0.6, 0.9, 7), np.array([1e4, 2e4, 3e4])
    keep("flutter_aircraft", flutter_figure(AircraftFlutterResult(
        "t", "", ResolvedAxis("mach", M, "1", "Mach"),
        ResolvedAxis("altitude_ft", h, "ft", "altitude"),
        ResolvedAxis("n_modes", np.array([10, 20]), "1", "modes"), 0.8,
        np.stack([np.add.outer(M - 0.8, 0 * h)] * 2), np.full((2, 3), 0.8),
        np.full((2, 3), 39.0))))
    U = np.linspace(50, 200, 16)
    keep("flutter_wing", flutter_figure(WingFlutterResult(
        "w", "", 1.0, ResolvedAxis("speed", U, "m/s", "speed"), U - 137, 137.0, 70.0, 180.0)))
    runs, results = sims
    keep("cases", cases_figure("two_state_sim", runs, results))
    for r, s in zip(runs, results):
        keep(f"case[{r.name}]", case_figure(r, s))
    shape = (2, 2, 3)
    metrics = {k: np.full(shape, 2.0) for k in ("peak_abs_u", "peak_abs_y", "settling_time",
                                               "control_activity", "final_gain_norm",
                                               "growth_rate")}
    metrics["diverged"] = np.zeros(shape)
    metrics["diverged"][0, 1, 2] = 1
    keep("transient", transient_figure(TransientResult(
        "t", "", np.array([0.0, 0.01]), np.array([0.1, 1.0]), np.array([0.0, 0.1, 1.0]),
        metrics, 0.05, 10.0, 1, {})))
    keep("tune", tune_figure(run_tune(parse_config({
        "name": "t", "model": two,
        "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
                 "nu": [0.1, 1.0, 2.0], "search": {"audit": 4}}}), jobs=1)))
    t = np.linspace(0.0, 20.0, 201)
    run = NS(t=t, gamma_c=0 * t + 0.01, gamma=0.01 * (1 - np.exp(-t)),
             u_applied=np.outer(np.sin(t), np.ones(5)), accel=np.outer(np.cos(t), [1.0, 0.5]),
             K_x_norm=1 - np.exp(-t))
    cases = [NS(name=n, run=run, diverged=False, accel_rms=0.5, dt=1e-3, convergence=None)
             for n in ("tracking_only", "nominal_flutter", "adaptive")]
    for c in cases:
        keep(f"suppression_{c.name}", sup_case(c))
    keep("suppression_accel", accel_comparison_figure(cases))
    keep("suppression_map", transient_map_figure(TransientMap(
        np.array([0.5, 1.0]), np.array([0.1, 1.0]), np.array([[1.0, np.inf], [0.5, np.nan]]),
        np.array([[False, True], [False, False]]), 1.0)))
    # the studies' .plot() (what a notebook cell shows)
    m = ([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])
    r = ocm.region(m, nu_x=np.logspace(-3, 3, 7), nu_y=np.logspace(-3, 3, 7),
                   sweep={"delta_B": [0.0, -0.1, -0.2]})
    for kind in ("region", "max_nu_vs_norm"):
        keep(f"study.region.plot({kind})", r.plot(kind))
    keep("study.delay_margin.plot", ocm.delay_margin(m, nu=[0.1, 1.0, 10.0]).plot())
    keep("study.simulate.plot", ocm.simulate(m, nu=0.1, gamma=10.0, t_final=1.0,
                                             x0=[1.0, 0.0]).plot())
    keep("study.tune.plot", ocm.tune(m, perturbations={"delta_A": [0.0, 0.1]}, nu=[0.1, 1.0],
                                     search={"audit": 4}).plot())
    return made


def test_no_figure_is_held_by_pyplot(all_figures):
    """Returned, not registered: a notebook's inline backend shows the returned figure
    through its display hook and, at the cell's end, every figure pyplot holds — a figure
    both returned and registered is shown twice.  Each was checked as it was made."""
    from matplotlib.figure import Figure

    assert len(all_figures) >= 25 and plt.get_fignums() == []
    for name, fig in all_figures.items():
        assert isinstance(fig, Figure) and fig.canvas.manager is None, name


def _final_legend_boxes(fig, **savefig_kw):
    """Legend extents and canvas size [px] of the last draw of a real ``savefig``.

    With ``bbox_inches="tight"`` matplotlib draws twice (once to measure, once cropped);
    the last draw is what the file holds, so its extents are compared with its canvas.
    """
    import io

    seen = []

    def on_draw(event):
        r = event.renderer
        legends = list(fig.legends) + [a.get_legend() for a in fig.axes if a.get_legend()]
        seen.append(([leg.get_window_extent(r) for leg in legends], (r.width, r.height)))

    cid = fig.canvas.mpl_connect("draw_event", on_draw)
    try:
        fig.savefig(io.BytesIO(), format="png", dpi=80, **savefig_kw)
    finally:
        fig.canvas.mpl_disconnect(cid)
    return seen[-1]


@pytest.mark.parametrize("tight", [False, True], ids=["plain", "bbox_tight"])
def test_legends_lie_inside_the_saved_figure(all_figures, tight):
    kw = {"bbox_inches": "tight"} if tight else {}
    outside = []
    n_legends = 0
    for name, fig in all_figures.items():
        boxes, (w, h) = _final_legend_boxes(fig, **kw)
        n_legends += len(boxes)
        for b in boxes:                                   # 1 px: anti-aliased edge
            if b.x0 < -1 or b.y0 < -1 or b.x1 > w + 1 or b.y1 > h + 1:
                outside.append((name, b.extents.round(1).tolist(), (w, h)))
    assert n_legends >= 20 and not outside


def test_simulation_title_names_a_given_plant():
    """``plant=`` is the true plant: the title says so (not "unperturbed plant").

    Cross-check: the same plant given as a perturbation of the model gives the same growth
    rate (the simulation used it) and the title lists the δ's instead.
    """
    import ocmsweep as ocm
    from ocmsweep.models.linear_model import perturb

    m = ([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])
    delta = {"delta_A": 0.15, "delta_B": -0.15}
    kw = dict(nu=0.1, gamma=100.0, t_final=2.0, x0=[1.0, 0.0])
    given = ocm.simulate(m, plant=perturb(m, **delta), **kw)
    as_delta = ocm.simulate(m, perturbation=delta, **kw)
    plain = ocm.simulate(m, **kw)
    assert given.result.growth_rate[0] == pytest.approx(as_delta.result.growth_rate[0],
                                                        rel=1e-9)
    assert given.result.growth_rate[0] > 0 > plain.result.growth_rate[0]
    t_given, t_delta, t_plain = (s.plot().get_suptitle() for s in (given, as_delta, plain))
    assert "given plant" in t_given and "unperturbed" not in t_given
    assert r"$\delta_A$ = 0.15" in t_delta and "given plant" not in t_delta
    assert "unperturbed plant" in t_plain
