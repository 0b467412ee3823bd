"""Figures of the flutter-suppression runs laid out as the paper's Figs. 12-14.

Each function takes results (:class:`ocmsweep.suppression.runs.CaseResult`,
:class:`ocmsweep.suppression.runs.TransientMap`) and returns a ``matplotlib`` figure; nothing
is computed here beyond unit conversion.
"""

from __future__ import annotations

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from .common import new_figure
from ..core.convergence import not_converged_label

__all__ = ["FIGURE_NUMBERS", "case_figure", "accel_comparison_figure", "transient_map_figure",
           "abscissa_figure", "figure_kinds", "suppression_figure", "suppression_figures"]

#: Paper figure of each run.
FIGURE_NUMBERS = {"tracking_only": 12, "nominal_flutter": 13, "adaptive": 14}

_TITLES = {"tracking_only": "tracking LQG only",
           "nominal_flutter": "tracking + nominal flutter LQR (LTR ρ = 0.5)",
           "adaptive": "tracking + OCM adaptive flutter control"}


def case_figure(case, *, title: str | None = None) -> Figure:
    """One run as in Figs. 12-14: γ and γ_c; elevator; the four flap channels (Eq. 33);
    both accelerometers; for the adaptive run also ``||K_x||_F``.

    Parameters
    ----------
    case : CaseResult
        With a time history (``case.run`` not None).
    title : str, optional

    Examples
    --------
    >>> fig = case_figure(result)          # doctest: +SKIP
    >>> fig.savefig("fig14.png")           # doctest: +SKIP
    """
    run = case.run
    if run is None:
        raise ValueError("the run has no time history (it became non-finite)")
    adaptive = case.name == "adaptive"
    n = 5 if adaptive else 4
    fig = new_figure((8.0, 2.0 * n + 0.6), layout="constrained")
    ax = fig.subplots(n, 1, sharex=True)
    t = run.t
    ax[0].plot(t, np.degrees(run.gamma_c), "k--", lw=1, label="γ_c")
    ax[0].plot(t, np.degrees(run.gamma), lw=1.2, label="γ")
    ax[0].set_ylabel("γ [deg]")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[1].plot(t, np.degrees(run.u_applied[:, 0]), lw=0.9)
    ax[1].set_ylabel("elevator [deg]")
    labels = ("u₁ (flap 1)", "δ₂ (flap 2 − 1)", "δ₃ (flap 3 − 2)", "δ₄ (flap 4 − 3)")
    for k in range(run.u_applied.shape[1] - 1):
        ax[2].plot(t, np.degrees(run.u_applied[:, 1 + k]), lw=0.7, label=labels[k])
    ax[2].set_ylabel("flap channels\napplied [deg]")
    ax[2].legend(loc="upper right", fontsize=7, ncol=2)
    ax[3].plot(t, run.accel[:, 0], lw=0.7, label="forward")
    ax[3].plot(t, run.accel[:, 1], lw=0.7, label="aft")
    ax[3].set_ylabel("accelerometers\n[m/s²]")
    ax[3].legend(loc="upper right", fontsize=8)
    if adaptive:
        ax[4].plot(t, run.K_x_norm, lw=1.0)
        ax[4].set_ylabel("‖K_x‖_F")
    ax[-1].set_xlabel("t [s]")
    for a in ax:
        a.grid(alpha=0.3)
    status = "diverged" if case.diverged else "bounded"
    step = f"dt = {1e3 * case.dt:.3g} ms" if np.isfinite(case.dt) else ""
    conv = case.convergence
    if conv is not None:
        step += (f", converged ({100 * conv.max_relative_change:.2g} % against 2 dt)"
                 if conv.converged else ", " + not_converged_label(conv))
    fig.suptitle(title or f"Fig. {FIGURE_NUMBERS.get(case.name, '?')} — "
                 f"{_TITLES.get(case.name, case.name)} ({status}; accel RMS last window "
                 f"{case.accel_rms:.3g} m/s²)\n{step}", fontsize=10,
                 color="k" if conv is None or conv.converged else "red")
    return fig


def accel_comparison_figure(cases, *, window: float = 15.0) -> Figure:
    """|Forward accelerometer| of each run over the last ``window`` seconds (log scale).

    Parameters
    ----------
    cases : sequence of CaseResult
    window : float
        Final window [s].

    Examples
    --------
    >>> fig = accel_comparison_figure(cases)      # doctest: +SKIP
    """
    fig = new_figure((8.0, 3.2), layout="constrained")
    ax = fig.subplots()
    for c in cases:
        if c.run is None:
            continue
        late = c.run.t >= c.run.t[-1] - window
        flag = not_converged_label(c.convergence)
        ax.semilogy(c.run.t[late], np.abs(c.run.accel[late, 0]) + 1e-12, lw=0.6,
                    label=f"{c.name} (RMS {c.accel_rms:.3g} m/s²{', ' + flag if flag else ''})")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|forward accelerometer| [m/s²]")
    ax.set_title(f"last {window:g} s of level flight", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def transient_map_figure(tmap) -> Figure:
    """Accelerometer RMS of run (c) over ``Γ_x`` scale × ``nu_x``, relative to run (b);
    diverged cells marked ×, cells not run (over the step budget) and not converged labelled.

    Parameters
    ----------
    tmap : TransientMap

    Examples
    --------
    >>> fig = transient_map_figure(tmap)          # doctest: +SKIP
    """
    fig = new_figure((6.4, 4.4), layout="constrained")
    ax = fig.subplots()

    rel = tmap.accel_rms / tmap.reference_rms
    shown = np.where(np.isfinite(rel), rel, np.nan)
    ok = shown[np.isfinite(shown)]
    norm = LogNorm(vmin=min(ok.min(), 0.5), vmax=max(ok.max(), 2.0)) if ok.size else None
    im = ax.imshow(shown, origin="lower", aspect="auto", cmap="coolwarm", norm=norm)
    ax.set_xticks(range(tmap.nu_x.size), [f"{v:g}" for v in tmap.nu_x])
    ax.set_yticks(range(tmap.gamma_scale.size), [f"{v:g}" for v in tmap.gamma_scale])
    for i in range(rel.shape[0]):
        for j in range(rel.shape[1]):
            if np.isnan(rel[i, j]):
                txt = "not run"
            else:
                txt = "×" if tmap.diverged[i, j] else f"{rel[i, j]:.3g}"
                if tmap.converged is not None and not tmap.converged[i, j]:
                    txt += "\n(not conv.)"
            ax.text(j, i, txt, ha="center", va="center", fontsize=8, color="black")
    ax.set_xlabel("ν_x")
    ax.set_ylabel("Γ_x scale (× paper, physical units)")
    ax.set_title("accel RMS, last window: adaptive / nominal (log colour; × diverged)",
                 fontsize=10)
    fig.colorbar(im, ax=ax)
    return fig


def abscissa_figure(analysis, *, title: str | None = None) -> Figure:
    """Spectral abscissa of A_cl∞ (Eq. 50) against ``nu_x`` with the exact stable set shaded.

    Parameters
    ----------
    analysis : SuppressionAnalysis
        ``nu_x``, ``spectral_abscissa`` and ``nu_x_stable``
        (:class:`ocmsweep.suppression.result.SuppressionAnalysis`).
    title : str, optional

    Examples
    --------
    >>> import numpy as np
    >>> from ocmsweep.suppression.result import SuppressionAnalysis
    >>> a = SuppressionAnalysis(np.array([1.0, 10.0]), np.array([0.5, -0.2]),
    ...                         np.array([0.18 + 39.9j]), np.array([-2.2 + 160.5j]),
    ...                         -0.26, -0.32, np.array([[5.73, np.inf]]), np.array([5.73]))
    >>> len(abscissa_figure(a).axes)
    1
    """
    fig = new_figure((6.4, 3.6), layout="constrained")
    ax = fig.subplots()
    nu = np.asarray(analysis.nu_x, dtype=float)
    ax.semilogx(nu, analysis.spectral_abscissa, "o-", ms=3, lw=1, label="max Re λ(A_cl∞)")
    ax.axhline(0.0, color="k", lw=0.6)
    top = float(nu.max()) if nu.size else 1.0
    for k, (lo, hi) in enumerate(np.asarray(analysis.nu_x_stable, dtype=float).reshape(-1, 2)):
        ax.axvspan(max(lo, float(nu.min()) if nu.size else lo), min(hi, top), color="tab:green",
                   alpha=0.15, lw=0, label="stable ν_x (exact, Eq. 50)" if k == 0 else None)
    ax.set_xlabel("ν_x")
    ax.set_ylabel("spectral abscissa [1/s]")
    ax.set_title(title or "asymptotic closed loop with K_ad∞ (Eq. 50)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


def figure_kinds(result) -> list:
    """The figures :func:`suppression_figure` can draw of ``result`` (file stems).

    Parameters
    ----------
    result : SuppressionResult

    Returns
    -------
    list of str
        ``fig12_tracking_only``, ``fig13_nominal_flutter``, ``fig14_adaptive`` (runs with a
        history), ``accel_last_window``, ``transient_map`` (with a map), then
        ``spectral_abscissa`` (always).
    """
    out = []
    runs = result.runs
    if runs is not None:
        out += [f"fig{FIGURE_NUMBERS[c.name]}_{c.name}" for c in runs.cases
                if c.run is not None and c.name in FIGURE_NUMBERS]
        out.append("accel_last_window")
        if runs.transient_map is not None:
            out.append("transient_map")
    return out + ["spectral_abscissa"]


def suppression_figure(result, kind: str) -> Figure:
    """One figure of a flutter-suppression result.

    Parameters
    ----------
    result : SuppressionResult
    kind : str
        One of :func:`figure_kinds` (``fig12``, ``fig13``, ``fig14`` are accepted for the
        runs' figures).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        ``kind`` not available for this result (e.g. no runs).
    """
    kinds = figure_kinds(result)
    short = {k.split("_", 1)[0]: k for k in kinds if k.startswith("fig")}
    kind = short.get(kind, kind)
    if kind not in kinds:
        hint = "" if result.runs is not None else " (the runs need simulate=True)"
        raise ValueError(f"kind must be one of {kinds}, got {kind!r}{hint}")
    if kind == "spectral_abscissa":
        return abscissa_figure(result.analysis)
    runs = result.runs
    if kind == "accel_last_window":
        return accel_comparison_figure(runs.cases, window=runs.window)
    if kind == "transient_map":
        return transient_map_figure(runs.transient_map)
    name = kind.split("_", 1)[1]
    return case_figure(next(c for c in runs.cases if c.name == name))


def suppression_figures(result) -> dict:
    """Every figure of the runs, by file stem (what ``flutter-suppression --simulate``
    writes as ``<name>_<stem>.png``): Figs. 12-14, the accelerometer comparison and the
    transient map.

    Parameters
    ----------
    result : SuppressionResult
        With runs.

    Returns
    -------
    dict
        ``{stem: Figure}``.
    """
    return {k: suppression_figure(result, k) for k in figure_kinds(result)
            if k != "spectral_abscissa"}
