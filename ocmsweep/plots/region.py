"""Figures of region sweeps: stable (nu_x, nu_y) regions (Figs. 6, 9), max stable nu against
the model-difference norm (Fig. 7) and the LTR trend.  Functions take results, return figures.

* :func:`region_figures` — every scenario, paged 12 panels to a figure; the stable shade is
  the sampled grid (cells with geometric edges), the boundary is drawn exactly
  (``1/nu_x + 1/nu_y = s_b`` for each exact boundary ``s_b``) over the whole axis.
* :func:`region_figure` — one page of :func:`region_figures`.
* :func:`max_nu_vs_norm_figure` — Fig. 7.
* :func:`ltr_trend_figure` — max stable nu and ``||L||_2`` against the LTR ``rho``.
"""

from __future__ import annotations

import math
import string

import numpy as np
import yaml
from matplotlib.lines import Line2D
from matplotlib.patches import PathPatch

from .common import (BOUNDARY_COLOUR, CRITICAL_COLOUR, STABLE_COLOUR,
                     common_and_varying, decade_ticks, fmt, legend_and_title,
                     log_edges, new_figure, panel_grid, scenario_label, stability_handles,
                     stable_cells_path)
from ..sweeps.region import RegionResult

__all__ = ["region_figures", "region_figure", "max_nu_vs_norm_figure", "ltr_trend_figure",
           "PANELS_PER_PAGE"]

PANELS_PER_PAGE = 12


def region_figures(result: RegionResult, *, per_page: int = PANELS_PER_PAGE) -> list:
    """All scenarios of a region sweep as stable-region panels, ``per_page`` to a figure.

    Parameters
    ----------
    result : RegionResult
    per_page : int
        Panels per figure; more scenarios go on further figures (none is dropped).

    Returns
    -------
    list of matplotlib.figure.Figure
        One figure per page, in scenario order.

    Examples
    --------
    The five LTR scenarios of Fig. 9 (Eq. (29), coarse 7 × 7 grid), four to a page:

    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.region import run_region
    >>> result = run_region(parse_config({"name": "two_state_ltr",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "plant": {"perturbation": {"delta_A": 0.15, "delta_B": -0.15}},
    ...     "sweep": {"nu_x": {"log": [1e-3, 1e3], "num": 7},
    ...               "nu_y": {"log": [1e-3, 1e3], "num": 7},
    ...               "rho": [None, 1.0, 0.1, 0.01, 0.001]}}), jobs=1)
    >>> figs = region_figures(result, per_page=4)
    >>> len(figs), [len(f.axes) for f in figs]
    (2, [4, 1])
    >>> print(figs[0].get_suptitle())
    two_state_ltr: $\\delta_A$ = 0.15, $\\delta_B$ = -0.15
    page 1 of 2: scenarios 1–4 of 5
    """
    n = len(result.scenarios)
    pages = max(1, math.ceil(n / per_page))
    return [region_figure(result, indices=range(k * per_page, min(n, (k + 1) * per_page)),
                          page=(k + 1, pages))
            for k in range(pages)]


def region_figure(result: RegionResult, *, indices=None, page=None):
    """Stable-region panels of the scenarios ``indices`` of a region sweep (Figs. 6 and 9).

    Parameters
    ----------
    result : RegionResult
    indices : iterable of int, optional
        Scenarios to draw (default: all; prefer :func:`region_figures` beyond 12).
    page : (int, int), optional
        ``(k, of)`` shown in the title when the scenarios are paged.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    One panel of the Fig. 6(b) case (Eq. (29), coarse 7 × 7 grid) with its critical
    diagonal ``nu = 1.17674`` annotated:

    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.region import run_region
    >>> result = run_region(parse_config({"name": "two_state",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "plant": {"perturbation": {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}},
    ...     "sweep": {"nu_x": {"log": [1e-3, 1e3], "num": 7},
    ...               "nu_y": {"log": [1e-3, 1e3], "num": 7}}}), jobs=1)
    >>> fig = region_figure(result)
    >>> len(fig.axes), [t.get_text() for t in fig.axes[0].texts]
    (1, ['ν = 1.177'])
    """
    scen = result.scenarios
    idx = list(range(len(scen)) if indices is None else indices)
    n = len(idx)
    ncol = min(n, 4)
    nrow = math.ceil(n / ncol)
    two_d = result.nu_y is not None
    same_norm, norm = common_and_varying([sc.observer_gain_norm for sc in scen])
    single_axes = {a.name for a in result.extra_axes if len(a.values) == 1}
    common = [scenario_label({k: v}) for k, v in _plant_perturbation(result).items()
              if k not in {a.name for a in result.extra_axes}]
    for a in result.extra_axes:
        if a.name in single_axes:
            common.append(scenario_label({a.name: float(a.values[0])}))
    if same_norm:
        common.append(rf"$\|L\|_2$ = {norm:.3g}")
    title = result.name + (": " + ", ".join(common) if common else "")
    if page is not None and page[1] > 1:
        title += (f"\npage {page[0]} of {page[1]}: scenarios {idx[0] + 1}–{idx[-1] + 1} "
                  f"of {len(scen)}")
    # fixed layout (no layout engine: it would measure every tick of every panel at each
    # draw); the 2-D panels share both axes, so only the outer ones carry tick labels
    fig, axes = panel_grid(nrow, ncol, n=n, panel=(3.0, 2.5), left=0.75, right=0.2,
                           wgap=0.45 if two_d else 0.85,
                           hgap=0.85 if n < nrow * ncol or not two_d else 0.4,
                           top=0.3, bottom=0.55,
                           sharex=True, sharey=two_d)
    for j, (ax, i) in enumerate(zip(axes, idx)):
        sc = scen[i]
        # the axes are shared: scales and limits are set once, on the first panel
        (_panel_2d if two_d else _panel_1d)(ax, result, sc, set_axes=j == 0)
        label = scenario_label(sc.params, None if same_norm else sc.observer_gain_norm,
                               skip=single_axes)
        letter = f"({_letter(i)})" if n > 1 or len(scen) > 1 else ""
        # a fixed title position: matplotlib would otherwise measure the tick labels of
        # every panel at each draw to keep the title clear of them
        ax.set_title(f"{letter} {label}".strip(), fontsize=9, y=1.0, pad=4)
        below = j + ncol < n                  # a visible panel below carries the x ticks
        ax.tick_params(labelbottom=not below, labelleft=(j % ncol == 0) or not two_d)
        if below:
            ax.set_xlabel("")
        if two_d and j % ncol:
            ax.set_ylabel("")
    handles = stability_handles(r"stable ($A_{cl}^\infty$ Hurwitz)", "unstable")
    if two_d:
        handles += [Line2D([], [], color=BOUNDARY_COLOUR, lw=1.2,
                           label=r"exact boundary $1/\nu_x + 1/\nu_y = s_b$"),
                    Line2D([], [], color="0.4", lw=0.8, ls="--", label=r"$\nu_x = \nu_y$"),
                    Line2D([], [], color=CRITICAL_COLOUR, marker="o", ls="", ms=4,
                           label=r"critical $\nu$ on the diagonal")]
    else:
        handles += [Line2D([], [], color="k", lw=1.2, label="spectral abscissa"),
                    Line2D([], [], color=CRITICAL_COLOUR, lw=0.8, label=r"critical $\nu_x$")]
    legend_and_title(fig, handles, ncol=5, title=title)
    return fig


def max_nu_vs_norm_figure(result: RegionResult):
    """Max stable diagonal ``nu`` against the model-difference norm (Fig. 7).

    ``result`` must have exactly one extra (perturbation) axis.  Scenarios stable for every
    ``nu`` (▲) or for none (×) have no value to plot: they are marked in a labelled strip
    above the axes (same x axis, no y scale), so they cannot be read as values.

    Each scenario is one point: x is its ``model_difference_norm`` ``||G_p - G_c||_σ-2``
    (Eq. 30, at the sweep's common ``σ``, shown in the axis label), y its
    ``max_stable_nu`` (supremum of the exact stable ``nu`` on ``nu_x = nu_y``) on a log
    axis.  The title names the extra axis and its first and last value.

    Parameters
    ----------
    result : RegionResult
        A region sweep over one perturbation axis (e.g. ``delta_B``).

    Returns
    -------
    matplotlib.figure.Figure
        The value axes first, then the marker strip when a scenario needs it.

    Raises
    ------
    IndexError
        If ``result`` has no extra axis.

    Examples
    --------
    Fig. 7: Eq. (29) with ``delta_B`` from 0 to -0.2 (coarse grid).  The first two
    scenarios are stable for every ``nu``; the max stable ``nu`` then falls as the norm
    grows:

    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.region import run_region
    >>> result = run_region(parse_config({"name": "two_state_fig7",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "sweep": {"nu_x": {"log": [1e-3, 1e3], "num": 7},
    ...               "nu_y": {"log": [1e-3, 1e3], "num": 7},
    ...               "delta_B": {"linear": [0.0, -0.2], "num": 5}}}), jobs=1)
    >>> [round(sc.max_stable_nu, 3) for sc in result.scenarios]
    [inf, inf, 6.657, 0.89, 0.168]
    >>> fig = max_nu_vs_norm_figure(result)
    >>> ax, strip = fig.axes
    >>> fig.get_suptitle()
    'two_state_fig7: $\\\\delta_B$ from 0 to -0.2'
    >>> [t.get_text() for t in ax.get_legend().get_texts()]
    ['max stable $\\\\nu$']
    >>> [t.get_text() for t in strip.get_yticklabels()], len(strip.get_lines()[0].get_xdata())
    (['stable for every $\\\\nu$'], 2)
    """
    axis = result.extra_axes[0]
    norm = np.array([sc.model_difference_norm for sc in result.scenarios])
    nu_max = np.array([sc.max_stable_nu for sc in result.scenarios])
    every, none = np.isinf(nu_max), np.isnan(nu_max)
    n_strip = int(every.any()) + int(none.any())
    fig = new_figure((5.4, 4.0 + 0.25 * n_strip), layout="constrained")
    gs = fig.add_gridspec(2, 1, height_ratios=[0.5 + 0.5 * n_strip, 10], hspace=0.02)
    ax = fig.add_subplot(gs[1])
    finite = np.isfinite(nu_max)
    ax.plot(norm[finite], nu_max[finite], "o-", color="#1f4e79", ms=4,
            label=r"max stable $\nu$")
    ax.set_yscale("log")
    if n_strip:
        _marker_strip(fig.add_subplot(gs[0], sharex=ax), norm, every, none)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    ax.set_xlabel(rf"$\|G_p - G_c\|_{{\sigma-2}}$   ($\sigma$ = {result.sigma:.4g})")
    ax.set_ylabel(r"max stable $\nu$ ($\nu_x = \nu_y$)")
    sym = scenario_label({axis.name: 0.0}).split(" =")[0]
    fig.suptitle(f"{result.name}: {sym} from {axis.values[0]:g} to {axis.values[-1]:g}",
                 fontsize=10)
    return fig


def ltr_trend_figure(result: RegionResult):
    """Max stable diagonal ``nu`` (top) and ``||L||_2`` (bottom) against the LTR ``rho``.

    ``rho = inf`` (no LTR) has no place on a log axis and is written in the title instead.

    The ``rho`` axis is inverted (decreasing ``rho``, i.e. more loop-transfer recovery, to
    the right).  Scenarios stable for every ``nu`` (▲) or for none (×) have no value to
    plot: they are marked in a labelled strip above the top axes (same ``rho`` axis, no
    y scale), so they cannot be read as values.

    Parameters
    ----------
    result : RegionResult
        A region sweep whose first extra axis is the LTR ``rho`` (Fig. 9); every
        scenario's ``max_stable_nu`` and ``observer_gain_norm`` are drawn.

    Returns
    -------
    matplotlib.figure.Figure
        Axes sharing the ``rho`` axis: max stable ``nu`` (first), ``||L||_2`` (second),
        then the marker strip when a scenario needs it.

    Raises
    ------
    IndexError
        If ``result`` has no extra axis.

    Examples
    --------
    Fig. 9's trend (Eq. (29), ``delta_A = 0.15``, ``delta_B = -0.15``, coarse grid): no
    stable ``nu`` without LTR (``||L||_2 = 9.53``, i.e. L ≈ [8.3, 4.7]^T), a growing
    stable range as ``rho`` decreases:

    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.region import run_region
    >>> result = run_region(parse_config({"name": "two_state_ltr",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "plant": {"perturbation": {"delta_A": 0.15, "delta_B": -0.15}},
    ...     "sweep": {"nu_x": {"log": [1e-3, 1e3], "num": 7},
    ...               "nu_y": {"log": [1e-3, 1e3], "num": 7},
    ...               "rho": [None, 1.0, 0.1, 0.01, 0.001]}}), jobs=1)
    >>> [round(sc.max_stable_nu, 3) for sc in result.scenarios]
    [nan, nan, 0.416, 5.691, inf]
    >>> fig = ltr_trend_figure(result)
    >>> ax, ax2, strip = fig.axes
    >>> bool(ax2.xaxis_inverted()), [t.get_text() for t in strip.get_yticklabels()]
    (True, ['stable for every $\\\\nu$', 'no stable $\\\\nu$'])
    >>> fig.get_suptitle()
    'two_state_ltr: LTR trend (no LTR: max stable $\\\\nu$ = none, $\\\\|L\\\\|_2$ = 9.53)'
    """
    rho = np.asarray(result.extra_axes[0].values, dtype=float)
    crit = np.array([sc.max_stable_nu for sc in result.scenarios])
    gain = np.array([sc.observer_gain_norm for sc in result.scenarios])
    finite_rho = np.isfinite(rho)
    every = finite_rho & np.isinf(crit)
    none = finite_rho & np.isnan(crit)
    n_strip = int(every.any()) + int(none.any())
    fig = new_figure((5.4, 5.4 + 0.25 * n_strip), layout="constrained")
    gs = fig.add_gridspec(3, 1, height_ratios=[0.3 + 0.3 * n_strip, 3, 2], hspace=0.02)
    ax = fig.add_subplot(gs[1])
    ax2 = fig.add_subplot(gs[2], sharex=ax)
    ok = finite_rho & np.isfinite(crit)
    ax.plot(rho[ok], crit[ok], "o-", color="#1f4e79", label=r"max stable $\nu$ (diagonal)")
    ax.set_yscale("log")
    ax.set_ylabel(r"max stable $\nu$")
    ax.legend(fontsize=8, loc="center left")
    ax.grid(alpha=0.3, which="both")
    ax.tick_params(labelbottom=False)
    ax2.plot(rho[finite_rho], gain[finite_rho], "s--", color="crimson", ms=5)
    ax2.set_xscale("log")
    ax2.set_yscale("log")
    ax2.invert_xaxis()
    ax2.set_xlabel(r"LTR $\rho$ (decreasing $\rightarrow$)")
    ax2.set_ylabel(r"$\|L\|_2$")
    ax2.grid(alpha=0.3, which="both")
    if n_strip:
        _marker_strip(fig.add_subplot(gs[0], sharex=ax), rho, every, none)
    title = f"{result.name}: LTR trend"
    if (~finite_rho).any():
        k = int(np.flatnonzero(~finite_rho)[0])
        title += (rf" (no LTR: max stable $\nu$ = {_nu_text(crit[k])}, "
                  rf"$\|L\|_2$ = {gain[k]:.3g})")
    fig.suptitle(title, fontsize=9)
    return fig


def _marker_strip(strip, x, every, none):
    """Scenarios without a max stable nu, one labelled row each, on an axes with no y scale."""
    rows = [(r"stable for every $\nu$", every, "^", "#1f4e79"),
            (r"no stable $\nu$", none, "x", "0.3")]
    rows = [r for r in rows if r[1].any()]
    for k, (_, mask, marker, colour) in enumerate(rows):
        strip.plot(x[mask], np.full(int(mask.sum()), float(k)), marker, color=colour, ms=7,
                   ls="", clip_on=False)
    strip.set_yticks(range(len(rows)), [r[0] for r in rows], fontsize=8)
    strip.set_ylim(len(rows) - 0.4, -0.6)                # first row on top
    strip.tick_params(axis="x", which="both", labelbottom=False, bottom=False)
    strip.tick_params(axis="y", length=0)
    for side in ("left", "right", "top"):
        strip.spines[side].set_visible(False)
    strip.grid(alpha=0.3, axis="x", which="both")


def _panel_2d(ax, result, sc, set_axes=True):
    nx, ny = result.nu_x.values, result.nu_y.values
    alpha = np.asarray(sc.spectral_abscissa, dtype=float)
    stable = np.where(np.isfinite(alpha), alpha < 0, False)
    # the stable cells as one path of merged rectangles: the same cells as a pcolormesh
    # of the grid, drawn as a few rectangles instead of one quad per grid point
    ax.add_patch(PathPatch(stable_cells_path(log_edges(nx), log_edges(ny), stable),
                           facecolor=STABLE_COLOUR, edgecolor="none", lw=0))
    lo_x, hi_x, lo_y, hi_y = nx.min(), nx.max(), ny.min(), ny.max()
    for s_b in np.asarray(sc.s_boundaries, dtype=float):
        cx, cy = _boundary_curve(s_b, lo_x, hi_x, lo_y, hi_y)
        if cx.size:
            ax.plot(cx, cy, color=BOUNDARY_COLOUR, lw=1.2)
    lo, hi = min(lo_x, lo_y), max(hi_x, hi_y)
    ax.plot([lo, hi], [lo, hi], color="0.4", lw=0.8, ls="--")
    for nu in sc.nu_critical:
        if lo <= nu <= hi:
            ax.plot([nu], [nu], "o", color=CRITICAL_COLOUR, ms=4, zorder=5)
            # the boundary crosses the diagonal with slope -1 (log-log): put the label off
            # the curve, along the diagonal, on a white box
            ax.annotate(f"ν = {nu:.4g}", (nu, nu), xytext=(-9, -9),
                        textcoords="offset points", ha="right", va="top", fontsize=8,
                        color=CRITICAL_COLOUR, zorder=6,
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85))
    if not stable.any() and np.asarray(sc.s_stable).size == 0:
        _note(ax, "no stable ν")
    elif stable.all() and np.asarray(sc.s_boundaries).size == 0:
        _note(ax, "stable for every ν", fc=STABLE_COLOUR)
    ax.set_xlabel(r"$\nu_x$")
    ax.set_ylabel(r"$\nu_y$")
    if not set_axes:
        return
    ax.set_xscale("log")
    ax.set_yscale("log")
    pad = 10.0                     # a one-point axis gets a decade either side of its value
    xlim = (lo_x, hi_x) if lo_x < hi_x else (lo_x / pad, hi_x * pad)
    ylim = (lo_y, hi_y) if lo_y < hi_y else (lo_y / pad, hi_y * pad)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    decade_ticks(ax.xaxis, *xlim)
    decade_ticks(ax.yaxis, *ylim)


def _panel_1d(ax, result, sc, set_axes=True):
    nx = result.nu_x.values
    a = sc.spectral_abscissa
    ax.plot(nx, a, color="k", lw=1.2)
    for lo, hi in np.asarray(sc.nu_diagonal_stable, dtype=float).reshape(-1, 2):
        # the exact stable nu_x intervals (0 / inf: unbounded), clipped to the axis
        ax.axvspan(max(lo, nx.min()), min(hi, nx.max()), color=STABLE_COLOUR, alpha=0.8, lw=0)
    ax.axhline(0, color="0.4", lw=0.8)
    for nu in sc.nu_critical:
        ax.axvline(nu, color=CRITICAL_COLOUR, lw=0.8)
        ax.annotate(rf"$\nu_x$ = {nu:.4g}", (nu, 0), xytext=(4, 6), textcoords="offset points",
                    fontsize=8, color=CRITICAL_COLOUR)
    if not np.any(a < 0) and np.asarray(sc.nu_diagonal_stable).size == 0:
        _note(ax, r"no stable $\nu_x$")
    ax.set_xlabel(r"$\nu_x$")
    ax.set_ylabel("spectral abscissa [1/s]")
    if set_axes:
        ax.set_xscale("log")
        decade_ticks(ax.xaxis, nx.min(), nx.max())


def _boundary_curve(s_b, lo_x, hi_x, lo_y, hi_y, n=400):
    """Points of 1/nu_x + 1/nu_y = s_b inside the box, dense on both branches."""
    if not (np.isfinite(s_b) and s_b > 0):
        return np.empty(0), np.empty(0)
    x1 = np.geomspace(lo_x, hi_x, n)
    x1 = x1[x1 > 1.0 / s_b]
    y1 = 1.0 / (s_b - 1.0 / x1)
    y2 = np.geomspace(lo_y, hi_y, n)
    y2 = y2[y2 > 1.0 / s_b]
    x2 = 1.0 / (s_b - 1.0 / y2)
    x = np.concatenate([x1, x2])
    y = np.concatenate([y1, y2])
    keep = (x >= lo_x / 1.5) & (x <= hi_x * 1.5) & (y >= lo_y / 1.5) & (y <= hi_y * 1.5)
    x, y = x[keep], y[keep]
    order = np.argsort(x)
    return x[order], y[order]


def _plant_perturbation(result) -> dict:
    """Non-zero plant perturbation of the stored config (common to every panel)."""
    try:
        cfg = yaml.safe_load(result.config_yaml) or {}
        pert = (cfg.get("plant") or {}).get("perturbation") or {}
    except (yaml.YAMLError, AttributeError):
        return {}
    return {k: float(v) for k, v in pert.items()
            if k.startswith("delta_") and isinstance(v, (int, float)) and v}


def _note(ax, text, fc="white"):
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=10,
            color="0.25", bbox=dict(boxstyle="round,pad=0.4", fc=fc, ec="0.6"))


def _letter(i):
    letters = string.ascii_lowercase
    return letters[i] if i < 26 else letters[i // 26 - 1] + letters[i % 26]


def _nu_text(v):
    if np.isnan(v):
        return "none"
    return fmt(v)
