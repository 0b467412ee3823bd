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

__all__ = ["FIGURE_NUMBERS", "case_figure", "accel_comparison_figure", "transient_map_figure"]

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
