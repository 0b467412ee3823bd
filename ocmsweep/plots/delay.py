"""Figure of delay-margin sweeps (Fig. 1 style).  Takes results, returns a figure.

* :func:`delay_figure` — the time-delay margin t_d of A_cl∞ against ``nu_x = nu_y`` (top)
  and the crossing frequency ω at which the margin is reached (bottom), one line per
  scenario.  A jump of t_d(ν) is where the crossing moves to another frequency; the bottom
  panel shows it.  ν ranges unstable without delay (t_d = 0) or stable for every delay are
  drawn as bars along the bottom / top edge instead of one marker per point.
"""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D

from .common import new_figure, scenario_label
from ..sweeps.delay import DelayResult

__all__ = ["delay_figure"]


def delay_figure(result: DelayResult, *, max_lines: int = 8, tau_bounds=None):
    """Delay margin t_d and crossing frequency ω against ``nu`` (diagonal sweeps).

    Parameters
    ----------
    result : DelayResult
        A diagonal sweep (one ``nu`` axis).
    max_lines : int
        At most this many scenarios are drawn (evenly chosen); the title says how many
        were left out.
    tau_bounds : (float, float), optional
        y-limits of the t_d panel [s].

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> fig = delay_figure(result)                 # doctest: +SKIP
    """
    nu = np.asarray(result.nu_axes[0].values, dtype=float)
    scen = result.scenarios
    pick = np.unique(np.linspace(0, len(scen) - 1, min(len(scen), max_lines)).round().astype(int))
    fig = new_figure((6.4, 6.0), layout="constrained")
    ax, axw = fig.subplots(2, 1, sharex=True, height_ratios=[3, 2])
    n_pick = len(pick)
    zero_colours, inf_colours = [], []          # the colours of the bars drawn, in order
    for k, i in enumerate(pick):
        sc = scen[i]
        finite = (sc.status == "finite") & np.isfinite(sc.tau)
        tau = np.where(finite, sc.tau, np.nan)
        om = np.where(finite, sc.omega, np.nan)
        label = scenario_label(sc.params) if sc.params else None
        line, = ax.plot(nu, tau, lw=1.4, label=label)
        c = line.get_color()
        axw.plot(nu, om, ".-", lw=0.9, ms=2.5, color=c)
        # bars: one row per scenario, stacked from the edge
        h = 0.012 + 0.018 * k
        for lo, hi in _runs(nu, sc.status == "unstable_at_zero"):
            zero_colours.append(c)
            ax.plot([lo, hi], [h, h], color=c, lw=3, solid_capstyle="butt",
                    transform=ax.get_xaxis_transform(), clip_on=False)
        for lo, hi in _runs(nu, sc.status == "delay_independent"):
            inf_colours.append(c)
            ax.plot([lo, hi], [1 - h, 1 - h], color=c, lw=3, ls=(0, (1, 1)),
                    transform=ax.get_xaxis_transform(), clip_on=False)
    any_zero, any_inf = bool(zero_colours), bool(inf_colours)
    ax.set_xscale("log")
    ax.set_ylabel(r"time-delay margin $t_d$ [s]")
    if tau_bounds is not None:
        ax.set_ylim(*tau_bounds)
    else:
        ax.set_ylim(bottom=0)
        top = ax.get_ylim()[1]
        frac = 0.012 + 0.018 * n_pick + 0.01      # axes height taken by the bars
        bottom = -frac * top / (1 - frac) if any_zero else 0.0
        ax.set_ylim(bottom, top * (1 + 1.5 * frac) if any_inf else top)
        if any_zero:
            ax.axhline(0, color="0.6", lw=0.6)
    axw.set_xscale("log")
    om_all = np.concatenate([np.asarray(scen[i].omega, dtype=float).ravel() for i in pick])
    om_all = om_all[np.isfinite(om_all) & (om_all > 0)]
    if om_all.size and om_all.max() / om_all.min() > 30:
        axw.set_yscale("log")
    axw.set_xlabel(r"$\nu_x = \nu_y$")
    axw.set_ylabel(r"crossing frequency $\omega$ [rad/s]")
    for a in (ax, axw):
        a.grid(alpha=0.3, which="both")
    handles, labels = ax.get_legend_handles_labels()
    # a bar's legend entry has the bars' colour when they share one, else a neutral
    # grey and the label says the colour is the scenario's
    for colours, ls, text in ((zero_colours, "-", r"unstable at $\tau$ = 0 ($t_d$ = 0)"),
                              (inf_colours, (0, (1, 1)), "stable for every delay")):
        if not colours:
            continue
        one = len(set(colours)) == 1
        handles.append(Line2D([], [], color=colours[0] if one else "0.3", lw=3, ls=ls))
        labels.append(text if one else text + " (scenario colour)")
    if handles:
        ax.legend(handles, labels, fontsize=7, loc="upper left", framealpha=0.9)
    at = "plant and observer inputs" if result.at == "both" else "plant input only"
    title = f"{result.name}: delay margin of $A_{{cl}}^\\infty$\n(delay at the {at})"
    if n_pick < len(scen):
        title += f"; {n_pick} of {len(scen)} scenarios drawn"
    fig.suptitle(title, fontsize=10)
    return fig


def _runs(nu, mask):
    """(first, last) nu of each contiguous run of ``mask``."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return []
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    return [(nu[s], nu[e]) for s, e in zip(starts, ends)]
