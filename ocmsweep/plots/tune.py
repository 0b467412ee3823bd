"""Figure of ``ocmsweep tune``.  Takes the result, returns a figure.

* :func:`tune_figure` — left: the worst-case delay margin t_d and the worst-case tracking
  measure against ν (log axis) with the robust stable set shaded and the recommendation
  marked; right: the Pareto front (worst-case t_d against tracking) with every robust
  candidate behind it and the recommendation on it.
"""

from __future__ import annotations

import numpy as np

from .common import new_figure
from ..sweeps.tune import TuneResult

__all__ = ["tune_figure"]


def tune_figure(result: TuneResult):
    """Worst-case t_d and tracking against ν, and the Pareto front.

    Parameters
    ----------
    result : TuneResult
        From :func:`ocmsweep.sweeps.tune.run_tune`.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.tune import run_tune
    >>> cfg = parse_config({"name": "t",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              "nu": [0.1, 1.0, 2.0], "search": {"audit": 4}}})
    >>> fig = tune_figure(run_tune(cfg, jobs=1))
    >>> len(fig.axes)
    3
    """
    r = result
    nu = r.nu
    td = r.array("delay_margin")
    tr = r.array("tracking")
    rs = r.array("robust_stable").astype(bool)
    fig = new_figure((11.0, 4.4), layout="constrained")
    ax, axp = fig.subplots(1, 2, width_ratios=[3, 2])
    lo_nu, hi_nu = nu.min(), nu.max()
    for a, b in r.robust_nu:
        a = max(a, lo_nu / 10) if a > 0 else lo_nu / 10
        b = min(b, hi_nu * 10)
        ax.axvspan(a, b, color="tab:green", alpha=0.12, lw=0,
                   label="robust stable set" if a == max(r.robust_nu[0][0], lo_nu / 10)
                   or r.robust_nu[0][0] == 0 else None)
    for bnd in r.boundaries:
        ax.axvline(bnd.nu, color="tab:green", lw=0.8, ls="--")
    td_plot = np.where(rs & np.isfinite(td), td, np.nan)
    ax.semilogx(nu, td_plot, "-", color="tab:blue", lw=1.5, label="worst-case $t_d$")
    ax.set_xlabel(r"$\nu$" + {"diagonal": r" ($\nu_x = \nu_y$)",
                              "fixed_nu_y": rf" = $\nu_x$ ($\nu_y$ = {r.nu_y:g})"
                              if r.nu_y is not None else "",
                              "no_K_y": r" = $\nu_x$ (no $K_y$)"}[r.mode])
    ax.set_ylabel("worst-case delay margin $t_d$ [s]", color="tab:blue")
    ax.set_xlim(lo_nu, hi_nu)
    ax.set_ylim(bottom=0)
    ax2 = ax.twinx()
    tr_plot = np.where(rs & np.isfinite(tr), tr, np.nan)
    ax2.semilogx(nu, tr_plot, "-", color="tab:orange", lw=1.2, label="worst-case tracking")
    ax2.set_ylabel(r"worst-case $\|T_{r\to e}\|_2 / \|T_{r\to y_{ref}}\|_2$", color="tab:orange")
    ax2.set_ylim(bottom=0)
    b = r.best
    req = r.requirement
    if req is not None and req.delay_margin is not None:
        ax.axhline(req.delay_margin, color="tab:red", lw=0.8, ls=":",
                   label=f"required $t_d$ = {req.delay_margin:g} s")
    if b is not None and np.isfinite(b.delay_margin):
        ax.plot([b.nu], [b.delay_margin], "*", color="tab:red", ms=12, zorder=5,
                label=f"recommended $\\nu$ = {b.nu:.4g}")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="best")
    title = f"{r.name}: robust choice over {r.box.k} perturbation axes"
    if req is not None and not req.satisfied and (req.delay_margin is not None
                                                  or req.tracking is not None):
        title += " (requirement NOT met)"
    ax.set_title(title, fontsize=10)

    ok = rs & np.isfinite(td) & np.isfinite(tr)
    axp.plot(tr[ok], td[ok], ".", color="0.6", ms=4, label="robust candidates")
    if r.pareto:
        idx = np.array(r.pareto)
        order = np.argsort(tr[idx])
        axp.plot(tr[idx][order], td[idx][order], "o-", color="tab:purple", ms=3.5, lw=1.2,
                 label="Pareto front")
    if b is not None and np.isfinite(b.delay_margin) and np.isfinite(b.tracking):
        axp.plot([b.tracking], [b.delay_margin], "*", color="tab:red", ms=12, zorder=5,
                 label="recommended")
    axp.set_xlabel("worst-case tracking [-]")
    axp.set_ylabel("worst-case $t_d$ [s]")
    axp.set_title("trade-off: delay margin against tracking", fontsize=10)
    axp.legend(fontsize=8, loc="best")
    return fig
