"""``ocmsweep lyapunov``: the Eq. (14) bounds beside the exact asymptotic intervals."""

from __future__ import annotations

import numpy as np

from ..defaults import JOBS
from ..config.limits import check_config_size
from ..config.spec import Config, RangeAxis, load_config
from ..io.jsonenc import interval, intervals, optional
from ..io.tables import Column, TableData, fmt_interval, scenario_columns
from ..sweeps.region import RegionResult, run_region

__all__ = ["lyapunov", "lyapunov_config", "lyapunov_summary", "lyapunov_tables"]


def lyapunov(*, config, jobs: int = JOBS) -> RegionResult:
    """Lyapunov bounds (Eqs. 8-14) and exact asymptotic intervals for every scenario.

    The (nu_x, nu_y) grid of the config is not evaluated (the bounds and the exact intervals
    do not need it); nothing is written.

    Parameters
    ----------
    config : str, Path or Config
    jobs : int
        Worker processes for the scenarios.
    """
    cfg = lyapunov_config(config)
    return run_region(cfg, jobs=jobs)


def lyapunov_config(config) -> Config:
    """The config :func:`lyapunov` runs: the given one with a one-point diagonal ν grid.

    Parameters
    ----------
    config : str, Path or Config

    Returns
    -------
    Config
        A copy (sizes checked first); ``sweep.nu_x`` one point, ``sweep.diagonal`` true.

    Examples
    --------
    >>> lyapunov_config("configs/scalar.yaml").sweep.diagonal
    True
    """
    cfg = config if isinstance(config, Config) else load_config(config)
    check_config_size(cfg, "lyapunov")           # sizes bounded before any allocation
    cfg = cfg.model_copy(deep=True)
    cfg.sweep.nu_x = RangeAxis(log=(1.0, 1.0), num=1)
    cfg.sweep.nu_y = None
    cfg.sweep.diagonal = True
    return cfg


def lyapunov_summary(result: RegionResult) -> dict:
    """JSON-ready (encoding :mod:`ocmsweep.io.jsonenc`, schema docs/json/lyapunov.schema.json).

    Per scenario the corrected reading (``feasible``, ranges), ``c`` and more.  In ranges and
    intervals an upper bound ``null`` is +inf and a lower bound is a number; a range is
    ``null`` when empty (infeasible); ``feasible`` is ``null`` when not computed.

    Parameters
    ----------
    result : RegionResult
        From :func:`lyapunov` (or any region sweep).

    Returns
    -------
    dict
        ``name``, ``axes`` and per scenario: ``params``, the corrected reading
        (``feasible``, ``nu_x_range``, ``nu_y_range``, ``reason``), ``c`` (c1 … c12 and
        cross terms, Eq. 11), ``literal`` (the reading of Eq. (14) as printed),
        ``assumptions_hold``, ``notes`` and ``asymptotic_nu_diagonal_stable`` (the exact
        intervals, for comparison).

    Examples
    --------
    The scalar system of Eqs. (19)-(20): the corrected bound certifies
    ``nu_y < c4 c5 / c6^2`` (docs/lyapunov_bounds.md), the exact intervals every ν:

    >>> s = lyapunov_summary(lyapunov(config="configs/scalar.yaml", jobs=1))
    >>> sc = s["scenarios"][0]
    >>> sc["feasible"], sc["nu_x_range"], sc["asymptotic_nu_diagonal_stable"]
    (True, [0.0, None], [[0.0, None]])
    >>> c = sc["c"]
    >>> round(sc["nu_y_range"][1], 4), round(c["c4"] * c["c5"] / c["c6"] ** 2, 4)
    (6.8629, 6.8629)
    >>> sc["literal"]["feasible"]
    False
    """
    out = []
    for sc in result.scenarios:
        lb = sc.lyapunov
        entry = {"params": {k: _param(v) for k, v in sc.params.items()}}
        if lb is None:
            entry.update(feasible=None, nu_x_range=None, nu_y_range=None, c=None,
                         reason="not computed: the plant has more states than the model")
        else:
            cor, lit = lb.corrected, lb.literal
            entry.update(feasible=cor.feasible, nu_x_range=_rng(cor.nu_x_range),
                         nu_y_range=_rng(cor.nu_y_range), reason=cor.reason,
                         c={k: optional(v) for k, v in lb.c.items()},
                         literal={"feasible": lit.feasible, "nu_x_range": _rng(lit.nu_x_range),
                                  "nu_y_range": _rng(lit.nu_y_range), "reason": lit.reason},
                         assumptions_hold=lb.assumptions_hold, notes=list(lb.notes))
        entry["asymptotic_nu_diagonal_stable"] = intervals(sc.nu_diagonal_stable)
        out.append(entry)
    return {"name": result.name, "axes": [a.name for a in result.extra_axes], "scenarios": out}


def _rng(r):
    return None if r is None else interval(r[0], r[1])


def _param(v):
    v = float(v)
    return None if not np.isfinite(v) else v


def lyapunov_tables(s: dict):
    """One row per scenario (raw values; CSV keeps full precision); reasons as notes.

    Columns: one per extra sweep axis, then the corrected reading of Eq. (14) (feasible,
    infeasible or not computed), its ν_x and ν_y ranges, the paper's literal Eq. (14), and
    the exact stable ν intervals of A_cl∞ (Eq. 18) on the diagonal ν_x = ν_y.

    Parameters
    ----------
    s : dict
        The summary of :func:`ocmsweep.workflows.lyapunov.lyapunov_summary`: ``name`` and
        ``scenarios``, each with ``params``, ``feasible``, ``nu_x_range``, ``nu_y_range``
        (``[lo, hi]``, ``hi`` ``None``: ∞; ``None``: empty), ``reason``, ``literal`` and
        ``asymptotic_nu_diagonal_stable``.

    Returns
    -------
    tables : list of TableData
        One table, titled ``"NAME: Lyapunov bounds (corrected reading of Eq. 14) vs
        A_cl∞"``.
    notes : list of str
        For each scenario where the corrected reading is not feasible: why.

    Examples
    --------
    The two-state system of Eq. (29) (Fig. 6(b) perturbation): the Lyapunov conditions
    cannot be met, while A_cl∞ is stable up to ν = 1.17674:

    >>> from ocmsweep.workflows.lyapunov import lyapunov, lyapunov_summary
    >>> summary = lyapunov_summary(lyapunov(config="configs/two_state.yaml", jobs=1))
    >>> (table,), notes = lyapunov_tables(summary)
    >>> [c.fmt(v) for c, v in zip(table.columns, table.rows[0])]
    ['infeasible', '—', '—', 'infeasible', '(0, 1.17674)']
    >>> print(notes[0])                                  # doctest: +ELLIPSIS
    infeasible — scenario: (14b') fails for every nu_x: c1 = 1 ≤ 2 c11 + c12 + c8 = 12.83; ...
    """
    feas = lambda v: "not computed" if v is None else ("feasible" if v else "infeasible")  # noqa: E731
    rng = lambda v: "—" if v is None else fmt_interval(v)  # noqa: E731
    ivs = lambda v: " ∪ ".join(fmt_interval(iv) for iv in v) or "none"  # noqa: E731
    scols, scells = scenario_columns([sc["params"] for sc in s["scenarios"]])
    cols = scols + [Column("corrected Eq. 14", "feasible", feas),
                    Column("Lyapunov ν_x", "nu_x_range", rng),
                    Column("Lyapunov ν_y", "nu_y_range", rng),
                    Column("paper's Eq. 14", "literal_feasible", feas),
                    Column("asymptotic ν (diag.)", "asymptotic_nu_diagonal_stable", ivs)]
    rows, notes = [], []
    for cells, sc in zip(scells, s["scenarios"]):
        where = ", ".join(f"{c.header}={c.fmt(v)}" for c, v in zip(scols, cells)) or "scenario"
        if not sc["feasible"]:
            notes.append(f"{feas(sc['feasible'])} — {where}: {sc['reason']}")
        lit = sc.get("literal", {}).get("feasible") if sc.get("literal") else None
        rows.append(cells + [sc["feasible"], sc["nu_x_range"], sc["nu_y_range"], lit,
                             sc["asymptotic_nu_diagonal_stable"]])
    title = f"{s['name']}: Lyapunov bounds (corrected reading of Eq. 14) vs A_cl∞"
    return [TableData(title, cols, rows)], notes
