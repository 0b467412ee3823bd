"""Figures of the time-domain commands (paper style).  Functions take results, return figures.

* :func:`cases_figure` — output, control input and adaptive-gain norm against time for
  several cases overlaid (Figs. 2, 3, 4(a), 5(a), 8); ``select`` picks the paper's groupings
  (e.g. Fig. 3: the two baselines).  A case that diverges or grows is drawn until it leaves
  the range of the settling cases and marked there, so it does not fill the panel.
* :func:`case_figure` — one case: output, control input and every adaptive gain entry
  against time (Figs. 4(b), 5(b)); a baseline (Γ = 0) case has no gains panel; a diverged
  case is drawn as magnitudes on log axes.
* :func:`transient_figure` — heat maps of the transient metrics over (ν, Γ scale), one row
  per τ, diverged points masked.
"""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.colors import LogNorm, Normalize
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import LogFormatterSciNotation, LogLocator, MaxNLocator

from .common import fmt, new_figure, save_figure
from ..models.linear_model import perturb
from ..sweeps.simulation import TransientResult

__all__ = ["cases_figure", "case_figure", "transient_figure", "case_title", "is_baseline",
           "signal_labels", "save_figure"]


def is_baseline(run) -> bool:
    """True for a non-adaptive (Γ_x = Γ_y = 0, or Γ scale 0) case.

    Parameters
    ----------
    run : ResolvedRun
        A resolved case, or any object with a ``params`` dict; its ``gamma_scale``,
        ``gamma_x_norm`` and ``gamma_y_norm`` are read (a missing key counts as 1, i.e.
        adaptive).

    Returns
    -------
    bool
        ``gamma_scale == 0`` or ``gamma_x_norm == gamma_y_norm == 0``.

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> is_baseline(NS(params={"gamma_x_norm": 0.0, "gamma_y_norm": 0.0, "gamma_scale": 1.0}))
    True
    >>> is_baseline(NS(params={"gamma_x_norm": 1e4, "gamma_y_norm": 1e4, "gamma_scale": 0.0}))
    True
    >>> is_baseline(NS(params={"gamma_x_norm": 1e4, "gamma_y_norm": 0.0}))
    False
    """
    p = run.params
    return p.get("gamma_scale", 1.0) == 0 or (p.get("gamma_x_norm", 1.0) == 0
                                                and p.get("gamma_y_norm", 1.0) == 0)


def case_title(run) -> str:
    """What a case is: baseline LQG / MRAC / OCM ν, with ρ (LTR), τ and the perturbation.

    Parts, comma separated after ``"<name>: "``: the kind (baseline LQG when
    :func:`is_baseline`, MRAC when ``nu_x = nu_y = 0``, else OCM with its ``nu``), the LTR
    ``rho`` when finite, ``||Γ_x||`` times the Γ scale for adaptive cases, ``tau`` [s] when
    non-zero, "given plant (≠ model)" when the run's plant is not the controller's model
    (a plant passed on its own, e.g. ``ocm.simulate(model, plant=...)``), and the non-zero
    ``delta_*`` of the perturbation ("unperturbed plant" when all are zero and the plant is
    the model).

    Parameters
    ----------
    run : ResolvedRun
        A resolved case, or any object with ``name`` and a ``params`` dict (``nu_x`` and
        ``nu_y`` are required for adaptive cases; ``rho``, ``tau``, ``gamma_*`` and
        ``perturbation`` are optional).

    Returns
    -------
    str
        The title (matplotlib mathtext).

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> print(case_title(NS(name="mrac", params={"nu_x": 0.0, "nu_y": 0.0, "tau": 0.0,
    ...   "rho": None, "gamma_x_norm": 1e4, "gamma_y_norm": 1e4, "gamma_scale": 1.0,
    ...   "perturbation": {}})))
    mrac: MRAC ($\\nu$ = 0), $\\|\\Gamma_x\\|$ = 1e+04, unperturbed plant
    >>> print(case_title(NS(name="ocm",   # doctest: +NORMALIZE_WHITESPACE
    ...   params={"nu_x": 1.175, "nu_y": 1.175, "tau": 0.1,
    ...   "rho": 1e-4, "gamma_x_norm": 1e4, "gamma_y_norm": 1e4, "gamma_scale": 0.5,
    ...   "perturbation": {"delta_A": 0.05, "delta_B": -0.05}})))
    ocm: OCM $\\nu_x = \\nu_y$ = 1.175, LTR $\\rho$ = 0.0001, $\\|\\Gamma_x\\|$ = 5e+03,
    $\\tau$ = 0.1 s, $\\delta_A$ = 0.05, $\\delta_B$ = -0.05
    """
    p = run.params
    if is_baseline(run):
        parts = [r"baseline LQG ($\Gamma$ = 0)"]
    elif p["nu_x"] == 0 and p["nu_y"] == 0:
        parts = [r"MRAC ($\nu$ = 0)"]
    elif p["nu_x"] == p["nu_y"]:
        parts = [rf"OCM $\nu_x = \nu_y$ = {p['nu_x']:g}"]
    else:
        parts = [rf"OCM $\nu_x$ = {p['nu_x']:g}, $\nu_y$ = {p['nu_y']:g}"]
    rho = p.get("rho")
    if rho is not None and np.isfinite(rho):
        parts.append(rf"LTR $\rho$ = {rho:g}")
    if not is_baseline(run):
        gx = p.get("gamma_x_norm", 0.0) * p.get("gamma_scale", 1.0)
        parts.append(rf"$\|\Gamma_x\|$ = {gx:.3g}")
    if p.get("tau", 0.0):
        parts.append(rf"$\tau$ = {p['tau']:g} s")
    pert = p.get("perturbation")
    if isinstance(pert, dict):
        nonzero = {k: v for k, v in pert.items()
                   if k.startswith("delta_") and isinstance(v, (int, float)) and v}
        given = _plant_is_not_the_model(run, nonzero)
        if given:
            parts.append(r"given plant ($\neq$ model)")
        if nonzero:
            parts.append(", ".join(rf"$\delta_{k[-1]}$ = {v:g}" for k, v in nonzero.items()))
        elif not given:
            parts.append("unperturbed plant")
    return f"{run.name}: " + ", ".join(parts)


def _plant_is_not_the_model(run, perturbation) -> bool:
    """True when the run's plant is not the controller's model times the perturbation.

    A plant passed on its own (``plant=`` or a ``plant:`` source) is then named as such
    instead of "unperturbed plant".  Runs without ``design``/``plant`` (hand-made) count
    as the model.
    """
    design, plant = getattr(run, "design", None), getattr(run, "plant", None)
    if design is None or plant is None:
        return False
    expected = perturb(design.model, **perturbation)
    return not all(np.shape(a) == np.shape(b) and np.array_equal(a, b)
                   for a, b in zip((plant.A, plant.B, plant.C, plant.D),
                                   (expected.A, expected.B, expected.C, expected.D)))


def cases_figure(name: str, runs, results, *, select=None, title=None):
    """Output y, input u and ‖K‖ against time, cases overlaid.

    Parameters
    ----------
    name : str
        Config name (title).
    runs, results : list
        :class:`~ocmsweep.sweeps.simulation.ResolvedRun` and their
        :class:`~ocmsweep.core.simulate.SimulationResult`.
    select : list of str, optional
        Names of the cases to draw, in this order (default: all).
    title : str, optional
        Figure title (default: ``name``).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    KeyError
        If a name in ``select`` is not a case.

    Examples
    --------
    The scalar system of Eqs. (19)-(20), a baseline and an OCM case (with a gains panel,
    because one case adapts):

    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.simulation import resolve_cases, run_cases
    >>> cfg = parse_config({"name": "scalar_sim",
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"defaults": {"gamma_x": 100.0, "gamma_y": 100.0, "x0": [1.0],
    ...                                 "t_final": 1.0},
    ...                    "cases": [{"name": "lqg", "gamma_x": 0.0, "gamma_y": 0.0},
    ...                              {"name": "ocm", "nu": 1.0, "tau": 0.01}]}})
    >>> runs = resolve_cases(cfg)
    >>> results = run_cases(runs)
    >>> fig = cases_figure(cfg.name, runs, results, title="demo")
    >>> len(fig.axes), fig.get_suptitle(), len(fig.legends[0].get_texts())
    (3, 'demo', 2)
    >>> fig = cases_figure(cfg.name, runs, results, select=["lqg"])   # baseline only
    >>> len(fig.axes)
    2
    """
    pairs = list(zip(runs, results))
    if select is not None:
        by_name = {r.name: (r, s) for r, s in pairs}
        missing = [n for n in select if n not in by_name]
        if missing:
            raise KeyError(f"no case named {missing[0]!r}")
        pairs = [by_name[n] for n in select]
    adaptive = any(not is_baseline(r) for r, _ in pairs)
    n_ax = 3 if adaptive else 2
    n_rows = (len(pairs) + 1 + 1) // 2                      # legend rows (2 columns)
    fig = new_figure((8.6, 2.4 * n_ax + 0.6 + 0.32 * n_rows), layout="constrained")
    axes = fig.subplots(n_ax, 1, sharex=True)
    grows = [bool(s.diverged[0]) or not (s.growth_rate[0] < 0) for _, s in pairs]
    y_top = _settled_range([s.y[0] for _, s in pairs], grows)
    u_top = _settled_range([s.u[0] for _, s in pairs], grows)
    handles, labels = [], []
    clipped = False
    g_settled = []
    for (run, res), g in zip(pairs, grows):
        tag = " (diverged)" if res.diverged[0] else " (grows)" if g else ""
        desc = case_title(run).split(": ", 1)[1]
        c1 = _clipped_plot(axes[0], res.t, res.y[0, :, 0], y_top if g else None)
        color = c1[0].get_color()
        c2 = _clipped_plot(axes[1], res.t, res.u[0, :, 0], u_top if g else None, color=color)
        clipped |= c1[1] or c2[1]
        if adaptive:
            if is_baseline(run):
                axes[2].plot([], [])
            else:
                gn = np.sqrt((res.K_x[0] ** 2).sum((-2, -1)) + (res.K_y[0] ** 2).sum((-2, -1)))
                axes[2].plot(res.t, gn, lw=1.0, color=color)
                if not g and np.isfinite(gn).any():
                    g_settled.append(np.nanmax(gn))
        handles.append(Line2D([], [], color=color, lw=1.4))
        labels.append(f"{run.name}{tag}\n{desc}")
    for ax, top in ((axes[0], y_top), (axes[1], u_top)):
        if top is not None and any(grows):
            ax.set_ylim(-top, top)
    axes[0].set_ylabel("output y")
    axes[1].set_ylabel("control input u")
    if adaptive:
        axes[2].set_ylabel(r"$\sqrt{\|K_x\|_F^2 + \|K_y\|_F^2}$")
        axes[2].set_yscale("log")
        if g_settled and any(grows):           # diverging gains leave through the top
            lo = axes[2].get_ylim()[0]
            axes[2].set_ylim(max(lo, max(g_settled) * 1e-4), max(g_settled) * 1e3)
    axes[-1].set_xlabel("time [s]")
    if clipped:
        handles.append(Line2D([], [], color="0.3", marker="^", ls="", ms=6))
        labels.append("leaves the plotted range\n(diverging case clipped)")
    fig.legend(handles, labels, loc="outside lower center", ncol=2 if len(labels) > 1 else 1,
               fontsize=7, frameon=False)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title or name, fontsize=10)
    return fig


def signal_labels(run, kind: str, count: int) -> list:
    """Legend labels of a run's ``"inputs"``, ``"outputs"`` or ``"states"``.

    The signal names of the run's models (plant first, then the controller's model; see
    :class:`~ocmsweep.models.linear_model.LinearModel`) when they are named and there are
    ``count`` of them, else ``$u_1$``, ``$y_1$``, ``$x_1$`` … (1-based).

    Parameters
    ----------
    run : ResolvedRun
        A resolved case (or any object; one without ``plant``/``design`` gets the
        defaults).
    kind : {"inputs", "outputs", "states"}
    count : int
        Number of signals drawn.

    Returns
    -------
    list of str

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> m = LinearModel.from_matrices([[-1.0]], [[1.0]], [[1.0]], output_names=["speed"])
    >>> run = NS(plant=m, design=NS(model=m))
    >>> signal_labels(run, "outputs", 1), signal_labels(run, "inputs", 1)
    (['speed'], ['$u_{1}$'])
    """
    names = _signal_names(run, kind, count)
    if names is not None:
        return list(names)
    symbol = {"inputs": "u", "outputs": "y", "states": "x"}[kind]
    return [f"${symbol}_{{{j + 1}}}$" for j in range(count)]


def _signal_names(run, kind, count):
    """The run's names of ``count`` signals of ``kind`` (plant first, then the model)."""
    for model in (getattr(run, "plant", None), getattr(getattr(run, "design", None), "model",
                                                       None)):
        names = getattr(model, kind[:-1] + "_names", None)
        if names is not None and len(names) == count:
            return names
    return None


def _gain_index(run, kind, count):
    """Row/column labels of a gain matrix: signal names, or 1-based indices."""
    names = _signal_names(run, kind, count)
    return list(names) if names is not None else [str(j + 1) for j in range(count)]


def case_figure(run, res):
    """One case: output, control input (commanded and applied) and each gain entry.

    A baseline case (Γ = 0) has only the output and input panels; a diverged case is drawn
    as magnitudes on log y axes so its growth and its early transient both stay readable.

    Every output ``y_j`` and input ``u_j`` is drawn against time [s], labelled with the
    model's signal names when it has them (:func:`signal_labels`); the applied input
    (after the delay ``tau`` and limits) is drawn dashed where it differs from the
    commanded one; the gains panel shows every entry of ``K_x`` and the entries of
    ``K_y`` that are not identically zero, indexed [input, state] / [input, output] by
    name or number.  The title is :func:`case_title`.

    Parameters
    ----------
    run : ResolvedRun
        The case (:func:`~ocmsweep.sweeps.simulation.resolve_cases`).
    res : SimulationResult
        Its simulation (:func:`~ocmsweep.sweeps.simulation.run_cases`); only the first
        batch member is drawn.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes (baseline) or three (adaptive), sharing the time axis.

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.simulation import resolve_cases, run_cases
    >>> cfg = parse_config({"name": "scalar_sim",
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"defaults": {"gamma_x": 100.0, "gamma_y": 100.0, "x0": [1.0],
    ...                                 "t_final": 1.0},
    ...                    "cases": [{"name": "lqg", "gamma_x": 0.0, "gamma_y": 0.0},
    ...                              {"name": "ocm", "nu": 1.0, "tau": 0.01}]}})
    >>> runs = resolve_cases(cfg)
    >>> results = run_cases(runs)
    >>> fig = case_figure(runs[0], results[0])          # baseline: no gains panel
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['output', 'control input']
    >>> fig = case_figure(runs[1], results[1])          # OCM, tau = 0.01 s
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['output', 'control input', 'adaptive gains']
    >>> [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    ['$u_{1}$', '$u_{1}$ applied']
    """
    baseline = is_baseline(run)
    n_ax = 2 if baseline else 3
    fig = new_figure((8.2, 2.4 * n_ax + 0.7), layout="constrained")
    axes = fig.subplots(n_ax, 1, sharex=True)
    t = res.t
    y_names = signal_labels(run, "outputs", res.y.shape[2])
    u_names = signal_labels(run, "inputs", res.u.shape[2])
    for j in range(res.y.shape[2]):
        axes[0].plot(t, res.y[0, :, j], lw=1.0, label=y_names[j])
    for j in range(res.u.shape[2]):
        axes[1].plot(t, res.u[0, :, j], lw=1.0, label=u_names[j])
        if not np.allclose(res.u_applied[0, :, j], res.u[0, :, j], equal_nan=True):
            axes[1].plot(t, res.u_applied[0, :, j], lw=0.8, ls="--",
                         label=f"{u_names[j]} applied")
    if not baseline:
        m, n = res.K_x.shape[2:]
        rows = _gain_index(run, "inputs", m)
        x_cols = _gain_index(run, "states", n)
        y_cols = _gain_index(run, "outputs", res.K_y.shape[3])
        for i in range(m):
            for j in range(n):
                axes[2].plot(t, res.K_x[0, :, i, j], lw=1.0,
                             label=f"$K_x$[{rows[i]}, {x_cols[j]}]")
            for j in range(res.K_y.shape[3]):
                if np.any(res.K_y[0, :, i, j] != 0):
                    axes[2].plot(t, res.K_y[0, :, i, j], lw=1.0, ls="-.",
                                 label=f"$K_y$[{rows[i]}, {y_cols[j]}]")
        axes[2].set_ylabel("adaptive gains")
    axes[0].set_ylabel("output")
    axes[1].set_ylabel("control input")
    axes[-1].set_xlabel("time [s]")
    diverged = bool(res.diverged[0])
    for ax in axes:
        ax.grid(alpha=0.3)
        if diverged:
            _log_magnitude(ax)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    title = case_title(run)
    if diverged:
        title += (f"\ndiverged at t = {res.diverged_time[0]:.4g} s "
                  "(magnitudes on log axes)")
    fig.suptitle(title, fontsize=10)
    return fig


_PLOTTED = ("peak_abs_u", "peak_abs_y", "settling_time", "control_activity", "final_gain_norm")
_NICE = {"peak_abs_u": "peak |u|", "peak_abs_y": "peak |y|", "settling_time": "settling time [s]",
         "control_activity": "control activity", "final_gain_norm": "final ‖K‖"}


def transient_figure(result: TransientResult, *, max_rows: int = 4):
    """Heat maps over (ν, Γ scale): one column per metric, one row per τ (up to ``max_rows``).

    Diverged runs are masked (grey): their values (up to the divergence threshold) would
    swamp the colour scale.  Undefined values of runs that did not diverge (e.g. a settling
    time of a growing run) are marked ×.

    The metrics drawn are ``peak_abs_u``, ``peak_abs_y``, ``settling_time`` [s],
    ``control_activity`` and ``final_gain_norm``, each with its own colour bar (log scale
    when the shown values are positive and span more than a factor 30).  With more
    ``tau`` values than ``max_rows``, rows are taken evenly from the first to the last.

    Parameters
    ----------
    result : TransientResult
        A transient map (:func:`~ocmsweep.sweeps.simulation.run_transient`).
    max_rows : int, optional
        Largest number of ``tau`` rows (default 4).

    Returns
    -------
    matplotlib.figure.Figure
        ``rows × 5`` heat-map axes, each with a colour-bar axes.

    Examples
    --------
    The scalar system of Eqs. (19)-(20) over 3 ``nu``, 2 Γ scales and 6 delays ``tau``
    [s]; with ``max_rows=2`` only the first and last ``tau`` are drawn:

    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.simulation import run_transient
    >>> result = run_transient(parse_config({"name": "scalar_transient",
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "transient": {"run": {"gamma_x": 100.0, "gamma_y": 100.0, "x0": [1.0],
    ...                           "t_final": 1.0},
    ...                   "nu": [0.0, 0.5, 1.0], "gamma_scale": [0.5, 1.0],
    ...                   "tau": [0.0, 0.01, 0.02, 0.03, 0.04, 0.05]}}), jobs=1)
    >>> fig = transient_figure(result, max_rows=2)
    >>> len(fig.axes)                                   # 2 x 5 panels + 10 colour bars
    20
    >>> [ax.get_ylabel() for ax in fig.axes if ax.get_ylabel()]
    ['$\\\\Gamma$ scale ($\\\\tau$ = 0 s)', '$\\\\Gamma$ scale ($\\\\tau$ = 0.05 s)']
    """
    n_tau = result.tau.size
    rows = np.unique(np.linspace(0, n_tau - 1, min(n_tau, max_rows)).round().astype(int))
    ncol = len(_PLOTTED)
    fig = new_figure((3.3 * ncol, 2.9 * rows.size + 0.8), layout="constrained")
    axes = fig.subplots(rows.size, ncol, squeeze=False)
    nu = result.nu
    gs = result.gamma_scale
    xi = np.arange(nu.size)
    yi = np.arange(gs.size)
    any_div = any_undef = False
    for r, i_t in enumerate(rows):
        div = np.asarray(result.metrics["diverged"][i_t]) > 0
        any_div |= bool(div.any())
        for c, name in enumerate(_PLOTTED):
            ax = axes[r, c]
            v = np.array(result.metrics[name][i_t], dtype=float)
            undefined = ~np.isfinite(v) & ~div
            any_undef |= bool(undefined.any())
            img = np.ma.masked_array(v, mask=div | ~np.isfinite(v))
            shown = img.compressed()
            norm, log = _norm(shown)
            cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.82")
            im = ax.imshow(img, origin="lower", aspect="auto", norm=norm, cmap=cmap,
                           interpolation="nearest")
            for (gy, gx) in zip(*np.nonzero(undefined)):      # white cell: not the grey
                ax.add_patch(Rectangle((gx - 0.5, gy - 0.5), 1, 1, fc="white", ec="none"))
                ax.text(gx, gy, "×", ha="center", va="center", color="crimson", fontsize=9)
            if log:
                cb = fig.colorbar(im, ax=ax, shrink=0.9,
                                  ticks=LogLocator(numticks=5),
                                  format=LogFormatterSciNotation())
            else:
                span = norm.vmax - norm.vmin           # enough digits to tell ticks apart
                mag = max(abs(norm.vmax), abs(norm.vmin))
                digits = 3 + max(0, int(np.ceil(np.log10(mag / span)))) if span > 0 else 4
                cb = fig.colorbar(im, ax=ax, shrink=0.9, ticks=MaxNLocator(4),
                                  format=f"%.{min(digits, 9)}g")
            cb.ax.tick_params(labelsize=7)
            cb.ax.minorticks_off()
            ax.set_xticks(xi, [fmt(x, 3) for x in nu], rotation=90 if nu.size > 8 else 0,
                          fontsize=7)
            ax.set_yticks(yi, [fmt(g, 3) for g in gs], fontsize=7)
            if r == rows.size - 1:
                ax.set_xlabel(r"$\nu = \nu_x = \nu_y$")
            if c == 0:
                ax.set_ylabel(rf"$\Gamma$ scale ($\tau$ = {result.tau[i_t]:.4g} s)")
            if r == 0:
                ax.set_title(_NICE.get(name, name.replace("_", " ")), fontsize=9)
    handles = []
    if any_div:
        handles.append(Patch(facecolor="0.82", edgecolor="0.5",
                             label="diverged (masked; values exceed the divergence threshold)"))
    if any_undef:
        handles.append(Line2D([], [], color="crimson", marker="x", ls="", ms=6,
                              markerfacecolor="white",
                              label="undefined, run not diverged (e.g. never settles)"))
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8,
                   frameon=False)
    fig.suptitle(f"{result.name}: transient metrics", fontsize=10)
    return fig


def _settled_range(series, grows):
    """3 × the largest |value| of the cases that settle (None if none settles)."""
    ok = [np.nanmax(np.abs(s)) for s, g in zip(series, grows) if not g and np.isfinite(s).any()]
    return 3.0 * max(ok) if ok and max(ok) > 0 else None


def _clipped_plot(ax, t, v, top, color=None):
    """Plot ``v`` until it first leaves ±top; mark the exit.  Returns (line, clipped)."""
    v = np.asarray(v, dtype=float)
    if top is None:
        (line,) = ax.plot(t, v, lw=1.0, color=color)
        return line, False
    out = ~(np.abs(v) <= top)
    if not out.any():
        (line,) = ax.plot(t, v, lw=1.0, color=color)
        return line, False
    k = int(np.argmax(out))
    (line,) = ax.plot(t[:k + 1], np.clip(v[:k + 1], -top, top), lw=1.0, color=color)
    sgn = 1.0 if (np.isfinite(v[k]) and v[k] > 0) or not np.isfinite(v[k]) else -1.0
    ax.plot([t[k]], [sgn * top * 0.97], "^" if sgn > 0 else "v", color=line.get_color(), ms=7,
            clip_on=False)
    return line, True


def _log_magnitude(ax):
    """Redraw every line of ``ax`` as its magnitude on a log axis (diverged cases)."""
    for line in ax.get_lines():
        y = np.abs(np.asarray(line.get_ydata(), dtype=float))
        line.set_ydata(np.where(y > 0, y, np.nan))
    ax.relim()
    ax.autoscale_view()
    ax.set_yscale("log")
    ax.set_ylabel("|" + ax.get_ylabel() + "|")


def _norm(values):
    """(norm, is_log): log colour scale over > 1.5 decades of positive values, else linear."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return Normalize(0, 1), False
    lo, hi = float(v.min()), float(v.max())
    if lo > 0 and hi / lo > 30:
        return LogNorm(vmin=lo, vmax=hi), True
    if hi == lo:
        hi = lo + (abs(lo) * 1e-3 or 1.0)
    return Normalize(vmin=lo, vmax=hi), False
