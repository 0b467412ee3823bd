"""Figures in the paper's styles.  Plotting functions take results and return a figure.

* :func:`region_figure` — stable (nu_x, nu_y) regions shaded over log axes, the exact
  boundary drawn and the critical diagonal nu annotated (Fig. 6); with a ``rho`` axis one
  panel per rho with ``||L||_2`` in the title (Fig. 9).
* :func:`max_nu_vs_norm_figure` — max stable ``nu_x = nu_y`` against
  ``||G_p - G_c||_σ-2`` along a one-axis perturbation sweep (Fig. 7).
* :func:`ltr_trend_figure` — critical ``nu`` and ``||L||_2`` against the LTR ``rho``.
* :func:`delay_figure` — time-delay margin t_d against ``nu_x = nu_y`` (Fig. 1).
* :func:`flutter_figure` — open-loop flutter boundary over Mach and altitude (Fig. 11), or
  the elastic damping against speed for a wing.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap

from ..io.hdf5 import atomic_path
from ..sweeps.delay import DelayResult
from ..sweeps.region import RegionResult

__all__ = ["region_figure", "max_nu_vs_norm_figure", "ltr_trend_figure", "delay_figure",
           "flutter_figure", "save_figure"]

_STABLE_CMAP = ListedColormap(["#ffffff", "#9ecae1"])


def region_figure(result: RegionResult, *, max_panels: int = 12):
    """Stable-region panels of a region sweep (Figs. 6 and 9).

    Parameters
    ----------
    result : RegionResult
    max_panels : int
        At most this many scenarios are drawn (evenly chosen along the sweep).

    Returns
    -------
    matplotlib.figure.Figure
    """
    scen = result.scenarios
    pick = np.unique(np.linspace(0, len(scen) - 1, min(len(scen), max_panels)).round().astype(int))
    n = pick.size
    ncol = min(n, 4 if n > 4 else n)
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 3.4 * nrow), squeeze=False,
                             layout="constrained")
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    for ax, i in zip(axes.ravel(), pick):
        sc = scen[i]
        if result.nu_y is None:
            _panel_1d(ax, result, sc)
        else:
            _panel_2d(ax, result, sc)
        ax.set_title(_title(sc.params, sc.observer_gain_norm), fontsize=9)
    if len(scen) > n:
        fig.suptitle(f"{result.name}: {n} of {len(scen)} scenarios", fontsize=10)
    else:
        fig.suptitle(result.name, fontsize=10)
    return fig


def max_nu_vs_norm_figure(result: RegionResult):
    """Max stable diagonal ``nu`` against the model-difference norm (Fig. 7).

    ``result`` must have exactly one extra (perturbation) axis.  Scenarios stable for every
    ``nu`` are drawn at the top edge with an upward marker; those stable for none are omitted.
    """
    axis = result.extra_axes[0]
    norm = np.array([sc.model_difference_norm for sc in result.scenarios])
    nu_max = np.array([sc.max_stable_nu for sc in result.scenarios])
    fig, ax = plt.subplots(figsize=(5.2, 3.8), layout="constrained")
    finite = np.isfinite(nu_max)
    ax.plot(norm[finite], nu_max[finite], "o-", color="#1f4e79", ms=4, label="max stable ν")
    if np.any(np.isinf(nu_max)):
        top = np.nanmax(nu_max[finite]) * 2 if finite.any() else 1.0
        ax.plot(norm[np.isinf(nu_max)], np.full(np.isinf(nu_max).sum(), top), "^", color="#1f4e79",
                label="stable for every ν")
    ax.legend(fontsize=8)
    ax.set_yscale("log")
    ax.set_xlabel(f"‖G_p − G_c‖σ-2   (σ = {result.sigma:.4g})")
    ax.set_ylabel("max stable ν (ν_x = ν_y)")
    ax.set_title(f"{result.name}: {axis.name} from {axis.values[0]:g} to {axis.values[-1]:g}",
                 fontsize=10)
    return fig


def ltr_trend_figure(result: RegionResult):
    """Largest finite critical ``nu`` and ``||L||_2`` against LTR ``rho`` (one ``rho`` axis)."""
    rho = result.extra_axes[0].values
    crit = np.array([sc.max_stable_nu for sc in result.scenarios])
    gain = np.array([sc.observer_gain_norm for sc in result.scenarios])
    finite_rho = np.isfinite(rho)
    fig, ax = plt.subplots(figsize=(5.4, 3.8), layout="constrained")
    ok = finite_rho & np.isfinite(crit)
    ax.plot(rho[ok], crit[ok], "o-", color="#1f4e79", label="max stable ν (diagonal)")
    every = finite_rho & np.isinf(crit)
    if every.any():
        top = np.nanmax(crit[ok]) * 3 if ok.any() else 1.0
        ax.plot(rho[every], np.full(every.sum(), top), "^", color="#1f4e79",
                label="stable for every ν")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.invert_xaxis()
    ax.set_xlabel("LTR ρ (decreasing →)")
    ax.set_ylabel("max stable ν")
    ax2 = ax.twinx()
    ax2.plot(rho[finite_rho], gain[finite_rho], "s--", color="crimson", ms=4, label="‖L‖₂")
    ax2.set_yscale("log")
    ax2.set_ylabel("‖L‖₂", color="crimson")
    lines = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    labels = ax.get_legend_handles_labels()[1] + ax2.get_legend_handles_labels()[1]
    ax.legend(lines, labels, fontsize=8, loc="best")
    ax.set_title(f"{result.name}: LTR trend", fontsize=10)
    return fig


def delay_figure(result: DelayResult, *, max_lines: int = 8, tau_bounds=None):
    """Delay margin t_d against ``nu`` on a log axis (Fig. 1), one line per scenario.

    Points unstable without delay are marked on the axis (t_d = 0); stable for every delay
    at the top edge.  Only for diagonal sweeps (one ``nu`` axis).
    """
    nu = result.nu_axes[0].values
    scen = result.scenarios
    pick = np.unique(np.linspace(0, len(scen) - 1, min(len(scen), max_lines)).round().astype(int))
    fig, ax = plt.subplots(figsize=(5.6, 3.9), layout="constrained")
    for i in pick:
        sc = scen[i]
        tau = np.where(np.isfinite(sc.tau) & (sc.tau > 0), sc.tau, np.nan)
        label = _title(sc.params) if sc.params else None
        line, = ax.plot(nu, tau, lw=1.4, label=label)
        zero = sc.status == "unstable_at_zero"
        if zero.any():
            ax.plot(nu[zero], np.zeros(zero.sum()), "x", color=line.get_color(), ms=4,
                    transform=ax.get_xaxis_transform())
        inf = sc.status == "delay_independent"
        if inf.any():
            ax.plot(nu[inf], np.ones(inf.sum()), "^", color=line.get_color(), ms=4,
                    transform=ax.get_xaxis_transform())
    ax.set_xscale("log")
    ax.set_xlabel("ν_x = ν_y")
    ax.set_ylabel("time-delay margin t_d [s]")
    if tau_bounds is not None:
        ax.set_ylim(*tau_bounds)
    else:
        ax.set_ylim(bottom=0)
    if any(sc.params for sc in scen):
        ax.legend(fontsize=7)
    at = "plant and observer inputs" if result.at == "both" else "plant input only"
    ax.set_title(f"{result.name}: delay at {at} (× unstable at τ = 0, ▲ any τ)", fontsize=9)
    return fig


def flutter_figure(result):
    """Stable/unstable map over (Mach, altitude) with the exact boundary per mode count
    (Fig. 11); for a wing, the largest elastic real part against speed."""
    fig, ax = plt.subplots(figsize=(5.6, 4.0), layout="constrained")
    if hasattr(result, "altitude"):
        M, h = result.mach.values, result.altitude.values
        ax.pcolormesh(M, h, (result.growth[0] < 0).T.astype(float), cmap=_STABLE_CMAP, vmin=0,
                      vmax=1, shading="nearest", rasterized=True)
        for k, n in enumerate(result.n_modes.values):
            ax.plot(result.flutter_mach[k], h, lw=1.5, label=f"{int(n)} modes")
        ax.set_xlabel("Mach")
        ax.set_ylabel("altitude [ft]")
        ax.legend(fontsize=8, title="flutter boundary", title_fontsize=8)
        ax.set_title(f"{result.name}: stable (blue) / flutter, fuel {result.fuel_fraction:.0%}",
                     fontsize=9)
    else:
        U = result.speed.values
        ax.plot(U, result.growth, color="k")
        ax.axhline(0, color="0.5", lw=0.8)
        if result.flutter_speed is not None:
            ax.axvline(result.flutter_speed, color="crimson", lw=0.8)
            ax.annotate(f"U_F = {result.flutter_speed:.4g} m/s\nω_F = {result.flutter_omega:.4g} rad/s",
                        (result.flutter_speed, 0), xytext=(6, 10), textcoords="offset points",
                        fontsize=8, color="crimson")
        ax.set_xlabel("speed [m/s]")
        ax.set_ylabel("max elastic real part [1/s]")
        ax.set_title(f"{result.name}: ρ = {result.density:g} kg/m³", fontsize=9)
    return fig


def save_figure(fig, path, dpi: int = 130) -> Path:
    """Save ``fig`` as PNG atomically and close it."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
    return path


def _panel_2d(ax, result, sc):
    nx, ny = result.nu_x.values, result.nu_y.values
    stable = (sc.spectral_abscissa < 0).astype(float)
    ax.pcolormesh(nx, ny, stable.T, cmap=_STABLE_CMAP, vmin=0, vmax=1, shading="nearest",
                  rasterized=True)
    for curve in sc.boundary_nu_y:
        ax.plot(nx, curve, color="k", lw=1.2)
    lo, hi = min(nx.min(), ny.min()), max(nx.max(), ny.max())
    ax.plot([lo, hi], [lo, hi], color="0.4", lw=0.8, ls="--")
    for nu in sc.nu_critical:
        if lo <= nu <= hi:
            ax.plot([nu], [nu], "o", color="crimson", ms=4)
            ax.annotate(f"ν = {nu:.4g}", (nu, nu), xytext=(6, -12), textcoords="offset points",
                        fontsize=8, color="crimson")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(nx.min(), nx.max())
    ax.set_ylim(ny.min(), ny.max())
    ax.set_xlabel("ν_x")
    ax.set_ylabel("ν_y")


def _panel_1d(ax, result, sc):
    nx = result.nu_x.values
    a = sc.spectral_abscissa
    ax.plot(nx, a, color="k", lw=1.2)
    ax.fill_between(nx, 0, 1, where=a < 0, transform=ax.get_xaxis_transform(),
                    color="#9ecae1", alpha=0.8, step="mid")
    ax.axhline(0, color="0.4", lw=0.8)
    for nu in sc.nu_critical:
        ax.axvline(nu, color="crimson", lw=0.8)
        ax.annotate(f"ν_x = {nu:.4g}", (nu, 0), xytext=(4, 6), textcoords="offset points",
                    fontsize=8, color="crimson")
    ax.set_xscale("log")
    ax.set_xlabel("ν_x")
    ax.set_ylabel("spectral abscissa [1/s]")


def _title(params: dict, gain_norm=None) -> str:
    """Panel title: scenario parameters (δ·, ρ) and, when given, ``||L||_2``."""
    parts = []
    for k, v in params.items():
        if k == "rho":
            parts.append("no LTR" if np.isinf(v) else f"ρ = {v:g}")
        else:
            parts.append(f"δ{k[-1]} = {v:g}")
    if gain_norm is not None:
        parts.append(f"‖L‖₂ = {gain_norm:.3g}")
    return ", ".join(parts)
