"""``ocmsweep lyapunov``: the Eq. (14) bounds beside the exact asymptotic intervals."""

from __future__ import annotations

import numpy as np

from ..defaults import JOBS
from ..config.limits import check_config_size
from ..config.spec import Config, RangeAxis, load_config
from ..io.jsonenc import interval, intervals, optional
from ..sweeps.region import RegionResult, run_region

__all__ = ["lyapunov", "lyapunov_summary"]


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
    cfg = config if isinstance(config, Config) else load_config(config)
    check_config_size(cfg, "lyapunov")           # sizes bounded before any allocation
    cfg = cfg.model_copy(deep=True)
    cfg.sweep.nu_x = RangeAxis(log=(1.0, 1.0), num=1)
    cfg.sweep.nu_y = None
    cfg.sweep.diagonal = True
    return run_region(cfg, jobs=jobs)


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
