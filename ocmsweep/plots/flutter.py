"""Figures of flutter sweeps (Fig. 11 and the wing speed sweep).  Take results, return figures.

* :func:`flutter_figure` — for the aircraft, stable/flutter shading over (Mach, altitude)
  with the exact boundary of every mode count (Fig. 11); for a wing, the largest elastic
  real part against speed with the flutter and divergence speeds marked.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D

from .common import STABLE_COLOUR, fmt, stability_handles

__all__ = ["flutter_figure"]

_STYLES = [dict(color="k", lw=2.6, ls="-"), dict(color="crimson", lw=1.4, ls="--"),
           dict(color="#2c7fb8", lw=1.2, ls=":"), dict(color="#d95f0e", lw=1.2, ls="-.")]


def flutter_figure(result):
    """Flutter map of an aircraft (Fig. 11) or the damping-vs-speed curve of a wing.

    Aircraft: the shade is the sign of the sampled growth rate of the first mode count,
    filled to the zero level of the growth rate interpolated between samples (so the shade
    ends at the data, not half a cell beyond it); the exact boundaries of every mode count
    are drawn on top in distinct line styles (thick solid under thin dashed, so coincident
    lines stay visible).

    Examples
    --------
    >>> fig = flutter_figure(result)               # doctest: +SKIP
    """
    fig, ax = plt.subplots(figsize=(6.0, 4.3), layout="constrained")
    if hasattr(result, "altitude"):
        _aircraft(ax, result)
    else:
        _wing(ax, result)
    return fig


def _aircraft(ax, result):
    M = np.asarray(result.mach.values, dtype=float)
    h = np.asarray(result.altitude.values, dtype=float)
    g = np.asarray(result.growth[0], dtype=float)          # (mach, altitude)
    g = np.where(np.isfinite(g), g, np.nanmax(np.where(np.isfinite(g), g, -np.inf)))
    if M.size > 1 and h.size > 1:
        lim = max(float(np.abs(g).max()), 1e-12) * 2
        ax.contourf(M, h, g.T, levels=[-lim, 0.0, lim], colors=[STABLE_COLOUR, "white"])
    handles = stability_handles(f"stable ({int(result.n_modes.values[0])} modes)", "flutter")
    for k, n in enumerate(result.n_modes.values):
        st = _STYLES[k % len(_STYLES)]
        ax.plot(result.flutter_mach[k], h, **st, zorder=3 + k)
        handles.append(Line2D([], [], **st, label=f"boundary, {int(n)} modes"))
    ax.set_xlim(M.min(), M.max())
    ax.set_ylim(h.min(), h.max())
    ax.set_xlabel("Mach")
    ax.set_ylabel("altitude [ft]")
    ax.grid(alpha=0.3)
    ax.legend(handles=handles, fontsize=8, loc="best", framealpha=0.9)
    ax.set_title(f"{result.name}: flutter boundary, fuel {result.fuel_fraction:.0%}",
                 fontsize=10)


def _wing(ax, result):
    U = np.asarray(result.speed.values, dtype=float)
    ax.plot(U, result.growth, color="k", label="max elastic real part")
    ax.axhline(0, color="0.5", lw=0.8)
    if result.flutter_speed is not None:
        ax.axvline(result.flutter_speed, color="crimson", lw=1.0,
                   label=rf"flutter $U_F$ = {fmt(result.flutter_speed)} m/s, "
                         rf"$\omega_F$ = {fmt(result.flutter_omega)} rad/s")
    if result.divergence_speed is not None and result.divergence_speed > U.max():
        ax.plot([], [], color="#2c7fb8", ls="--",
                label=rf"divergence $U_D$ = {fmt(result.divergence_speed)} m/s (off the axis)")
    elif result.divergence_speed is not None:
        ax.axvline(result.divergence_speed, color="#2c7fb8", lw=1.0, ls="--",
                   label=rf"divergence $U_D$ = {fmt(result.divergence_speed)} m/s")
    else:
        ax.plot([], [], color="#2c7fb8", ls="--",
                label=f"no divergence up to {fmt(U.max())} m/s")
    ax.set_xlabel("speed [m/s]")
    ax.set_ylabel("max elastic real part [1/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(rf"{result.name}: $\rho$ = {result.density:g} kg/m³", fontsize=10)
