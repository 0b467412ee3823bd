"""Figures of the time-domain commands (paper style).  Functions take results, return figures.

* :func:`cases_figure` — output, control input and adaptive-gain norm against time for all
  cases of a config, overlaid (Figs. 2, 3, 4(a), 5(a), 8).
* :func:`case_figure` — one case: output, control input and every adaptive gain entry
  against time (Figs. 4(b), 5(b)).
* :func:`transient_figure` — heat maps of the transient metrics over (ν, Γ scale), one row
  per τ.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import LogNorm

from .figures import save_figure  # noqa: F401  (re-exported for the workflows)
from ..sweeps.simulation import TransientResult

__all__ = ["cases_figure", "case_figure", "transient_figure", "save_figure"]


def _ylim(ax, series, diverged):
    """Limit the y-range to the settling cases when some diverge or grow (marked in the legend)."""
    ok = [np.nanmax(np.abs(s)) for s, d in zip(series, diverged)
          if not d and np.isfinite(s).any()]
    if ok and any(diverged):
        top = 3.0 * max(ok)
        ax.set_ylim(-top, top)


def cases_figure(name: str, runs, results):
    """Output y, input u and ‖K‖ against time, every case overlaid."""
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 7.5), sharex=True, layout="constrained")
    ys, us, dv = [], [], []
    for run, res in zip(runs, results):
        grows = bool(res.diverged[0]) or not (res.growth_rate[0] < 0)
        lab = run.name + (" (diverged)" if res.diverged[0] else " (grows)" if grows else "")
        (line,) = axes[0].plot(res.t, res.y[0, :, 0], lw=1.0, label=lab)
        axes[1].plot(res.t, res.u[0, :, 0], lw=1.0, color=line.get_color())
        gn = np.sqrt((res.K_x[0] ** 2).sum((-2, -1)) + (res.K_y[0] ** 2).sum((-2, -1)))
        axes[2].plot(res.t, gn, lw=1.0, color=line.get_color())
        ys.append(res.y[0])
        us.append(res.u[0])
        dv.append(grows)
    _ylim(axes[0], ys, dv)
    _ylim(axes[1], us, dv)
    axes[0].set_ylabel("output y")
    axes[1].set_ylabel("control input u")
    axes[2].set_ylabel(r"$\sqrt{\|K_x\|_F^2 + \|K_y\|_F^2}$")
    axes[2].set_yscale("log")
    axes[2].set_xlabel("time [s]")
    axes[0].legend(fontsize=7, loc="best")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(name, fontsize=10)
    return fig


def case_figure(run, res):
    """One case: output, control input (commanded and applied) and each gain entry."""
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 7.0), sharex=True, layout="constrained")
    t = res.t
    for j in range(res.y.shape[2]):
        axes[0].plot(t, res.y[0, :, j], lw=1.0, label=f"y{j + 1}")
    for j in range(res.u.shape[2]):
        axes[1].plot(t, res.u[0, :, j], lw=1.0, label=f"u{j + 1}")
        if not np.allclose(res.u_applied[0, :, j], res.u[0, :, j], equal_nan=True):
            axes[1].plot(t, res.u_applied[0, :, j], lw=0.8, ls="--", label=f"u{j + 1} applied")
    m, n = res.K_x.shape[2:]
    for i in range(m):
        for j in range(n):
            axes[2].plot(t, res.K_x[0, :, i, j], lw=1.0, label=f"K_x[{i + 1},{j + 1}]")
        for j in range(res.K_y.shape[3]):
            if np.any(res.K_y[0, :, i, j] != 0):
                axes[2].plot(t, res.K_y[0, :, i, j], lw=1.0, ls="-.", label=f"K_y[{i + 1},{j + 1}]")
    axes[0].set_ylabel("output")
    axes[1].set_ylabel("control input")
    axes[2].set_ylabel("adaptive gains")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    p = run.params
    title = f"{run.name}: ν_x={p['nu_x']:g}, ν_y={p['nu_y']:g}, τ={p['tau']:g} s"
    if res.diverged[0]:
        title += f" — diverged at t={res.diverged_time[0]:.4g} s"
    fig.suptitle(title, fontsize=10)
    return fig


_PLOTTED = ("peak_abs_u", "peak_abs_y", "settling_time", "control_activity", "final_gain_norm")


def transient_figure(result: TransientResult, *, max_rows: int = 4):
    """Heat maps over (ν, Γ scale): one column per metric, one row per τ (up to ``max_rows``)."""
    n_tau = result.tau.size
    rows = np.unique(np.linspace(0, n_tau - 1, min(n_tau, max_rows)).round().astype(int))
    ncol = len(_PLOTTED)
    fig, axes = plt.subplots(rows.size, ncol, figsize=(3.2 * ncol, 2.8 * rows.size),
                             squeeze=False, layout="constrained")
    nu = result.nu
    gs = result.gamma_scale
    xi = np.arange(nu.size)
    yi = np.arange(gs.size)
    for r, i_t in enumerate(rows):
        for c, name in enumerate(_PLOTTED):
            ax = axes[r, c]
            v = np.array(result.metrics[name][i_t], dtype=float)
            finite = v[np.isfinite(v) & (v > 0)]
            norm = LogNorm(vmin=finite.min(), vmax=max(finite.max(), finite.min() * 1.0001)) \
                if finite.size else None
            img = np.where(np.isfinite(v), v, np.nan)
            im = ax.imshow(img, origin="lower", aspect="auto", norm=norm, cmap="viridis",
                           interpolation="nearest")
            bad = ~np.isfinite(v) | (result.metrics["diverged"][i_t] > 0)
            for (gy, gx) in zip(*np.nonzero(bad)):
                ax.text(gx, gy, "×", ha="center", va="center", color="red", fontsize=8)
            fig.colorbar(im, ax=ax, shrink=0.85)
            ax.set_xticks(xi, [f"{x:.3g}" for x in nu], rotation=90, fontsize=6)
            ax.set_yticks(yi, [f"{g:.3g}" for g in gs], fontsize=6)
            if r == rows.size - 1:
                ax.set_xlabel("ν = ν_x = ν_y")
            if c == 0:
                ax.set_ylabel(f"Γ scale (τ = {result.tau[i_t]:.4g} s)")
            if r == 0:
                ax.set_title(name.replace("_", " "), fontsize=9)
    fig.suptitle(f"{result.name}: transient metrics (× = unstable/diverged or undefined)",
                 fontsize=10)
    return fig
