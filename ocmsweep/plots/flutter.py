"""Figures of flutter sweeps (Fig. 11 and the wing speed sweep).  Take results, return figures.

* :func:`flutter_figure` — for the aircraft, stable/flutter shading over (Mach, altitude)
  with the exact boundary of every mode count (Fig. 11); for a wing, the largest elastic
  real part against speed with the flutter and divergence speeds marked.
"""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D

from .common import STABLE_CMAP, STABLE_COLOUR, fmt, linear_edges, new_figure, stability_handles

__all__ = ["flutter_figure"]

_STYLES = [dict(color="k", lw=2.6, ls="-"), dict(color="crimson", lw=1.4, ls="--"),
           dict(color="#2c7fb8", lw=1.2, ls=":"), dict(color="#d95f0e", lw=1.2, ls="-.")]


def flutter_figure(result):
    """Flutter map of an aircraft (Fig. 11) or the damping-vs-speed curve of a wing.

    Aircraft: the shade is where the sampled growth rate of the first mode count is negative.
    When, at every altitude, the samples are stable below one Mach and unstable above it, the
    shade ends at that altitude's exact flutter Mach (if it lies between the two samples), so
    shade and boundary meet; otherwise the sampled cells are drawn with edges midway between
    samples.  The exact boundaries of every mode count are drawn on top in distinct line
    styles (thick solid under thin dashed, so coincident lines stay visible).

    Wing: the largest elastic real part [1/s] against speed [m/s], with vertical lines at
    the flutter speed U_F (its frequency ω_F [rad/s] in the legend) and the divergence
    speed U_D; a divergence speed beyond the axis, or none, is stated in the legend.

    Parameters
    ----------
    result : AircraftFlutterResult or WingFlutterResult
        A flutter sweep (:func:`~ocmsweep.sweeps.flutter.run_flutter`); a result with an
        ``altitude`` axis is drawn as an aircraft map, anything else as a wing.

    Returns
    -------
    matplotlib.figure.Figure
        One axes; the caller saves (:func:`~ocmsweep.plots.common.save_figure`) or closes it.

    Examples
    --------
    Hand-made results: an aircraft whose growth rate is ``Mach - 0.8`` [1/s] at every
    altitude (flutter Mach 0.8, 39 rad/s) for 10 and 20 modes, and a wing with growth
    rate ``U - 137`` [1/s]:

    >>> from ocmsweep.config.spec import ResolvedAxis
    >>> from ocmsweep.sweeps.flutter import AircraftFlutterResult, WingFlutterResult
    >>> M, h = np.linspace(0.6, 0.9, 7), np.array([1e4, 2e4, 3e4])
    >>> aircraft = AircraftFlutterResult("demo", "", ResolvedAxis("mach", M, "1", "Mach"),
    ...     ResolvedAxis("altitude_ft", h, "ft", "altitude"),
    ...     ResolvedAxis("n_modes", np.array([10, 20]), "1", "modes"), 0.8,
    ...     np.stack([np.add.outer(M - 0.8, 0 * h)] * 2), np.full((2, 3), 0.8),
    ...     np.full((2, 3), 39.0))
    >>> fig = flutter_figure(aircraft)
    >>> ax = fig.axes[0]
    >>> len(fig.axes), ax.get_title()
    (1, 'demo: flutter boundary, fuel 80%')
    >>> [t.get_text() for t in ax.get_legend().get_texts()]
    ['stable (10 modes)', 'flutter', 'boundary, 10 modes', 'boundary, 20 modes']
    >>> U = np.linspace(50.0, 200.0, 16)
    >>> wing = WingFlutterResult("w", "", 1.0, ResolvedAxis("speed", U, "m/s", "speed"),
    ...                          U - 137.0, 137.0, 70.0, 180.0)
    >>> fig = flutter_figure(wing)
    >>> [t.get_text() for t in fig.axes[0].get_legend().get_texts()][1:]
    ['flutter $U_F$ = 137 m/s, $\\\\omega_F$ = 70 rad/s', 'divergence $U_D$ = 180 m/s']
    """
    fig = new_figure((6.0, 4.3), layout="constrained")
    ax = fig.subplots()
    if hasattr(result, "altitude"):
        _aircraft(ax, result)
    else:
        _wing(ax, result)
    return fig


def _aircraft(ax, result):
    M = np.asarray(result.mach.values, dtype=float)
    h = np.asarray(result.altitude.values, dtype=float)
    g = np.asarray(result.growth[0], dtype=float)          # (mach, altitude)
    stable = np.isfinite(g) & (g < 0)
    edge = _stable_edge(M, stable, np.asarray(result.flutter_mach[0], dtype=float))
    if edge is not None:                 # stable below one Mach per altitude: shade to it
        ax.fill_betweenx(h, M.min(), edge, color=STABLE_COLOUR, lw=0)
    else:                                # anything else: the sampled cells, edges between samples
        ax.pcolormesh(linear_edges(M), linear_edges(h), stable.T.astype(float),
                      cmap=STABLE_CMAP, vmin=0, vmax=1, shading="flat", rasterized=True)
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


def _stable_edge(M, stable, flutter_mach):
    """Per altitude the Mach where the sampled stable run from the left ends, or None.

    None unless every altitude is stable on a leading run of samples only; the edge is the
    exact flutter Mach when it lies between the last stable and first unstable sample, else
    their midpoint (the first/last sample when all are unstable/stable).
    """
    edges = []
    for j in range(stable.shape[1]):
        st = stable[:, j]
        k = int(np.argmin(st)) if not st.all() else st.size
        if st[k:].any():
            return None
        if k == 0:
            edges.append(M[0])
        elif k == st.size:
            edges.append(M[-1])
        else:
            fm = flutter_mach[j]
            edges.append(fm if np.isfinite(fm) and M[k - 1] <= fm <= M[k]
                         else 0.5 * (M[k - 1] + M[k]))
    return np.array(edges)
