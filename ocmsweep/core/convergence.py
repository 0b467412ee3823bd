"""Step-refinement checks of time-domain results.

A fixed-step result is reported at its step ``dt`` and the same run is made at
``dt_check = 2 dt``: every reported metric is compared, and the result is *converged* when
the largest relative change is at most :data:`CONVERGENCE_RTOL`.  Reporting the finer run
makes the change an upper bound of its own error for any order ≥ 1 (Richardson: the error of
the finer run is the change / (2^p − 1)).  Verdicts (diverged or not) must agree exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["CONVERGENCE_RTOL", "Convergence", "compare_metrics", "not_converged_label"]

#: Largest relative change of a reported metric under step refinement for a result to count
#: as converged (1 %).
CONVERGENCE_RTOL = 0.01


@dataclass(frozen=True)
class Convergence:
    """How a time-domain result changes when its step is refined.

    Attributes
    ----------
    dt, dt_check : float
        Step of the reported run and of the check run (``2 dt``) [s].
    max_relative_change : float
        Largest ``|m_check - m| / max(|m|, |m_check|, floor)`` over the metrics
        (``inf`` when a verdict flips or a metric is finite in one run only).
    changes : dict
        That relative change per metric name.
    converged : bool
        ``max_relative_change <= rtol`` and the verdicts agree.
    rtol : float
        The threshold used (:data:`CONVERGENCE_RTOL`).
    """

    dt: float
    dt_check: float
    max_relative_change: float
    changes: dict = field(default_factory=dict)
    converged: bool = True
    rtol: float = CONVERGENCE_RTOL

    def to_dict(self) -> dict:
        """The JSON form: ``dt``, ``dt_check``, ``max_relative_change``, ``converged``.

        Returns
        -------
        dict
            ``max_relative_change`` is ``None`` when infinite (a verdict flipped).

        Examples
        --------
        >>> Convergence(5e-4, 1e-3, 0.002).to_dict()["max_relative_change"]
        0.002
        """
        mrc = self.max_relative_change
        return {"dt": self.dt, "dt_check": self.dt_check,
                "max_relative_change": float(mrc) if np.isfinite(mrc) else None,
                "converged": bool(self.converged)}


def compare_metrics(metrics: dict, check: dict, *, dt: float, dt_check: float,
                    verdicts=("diverged",), floor: float = 1e-12, floors=None,
                    rtol: float = CONVERGENCE_RTOL) -> Convergence:
    """Compare the metrics of a run with those of its refined-step check.

    Parameters
    ----------
    metrics, check : dict
        Metric name → value (float, or bool for the names in ``verdicts``) of the reported
        run and of the check run; ``None`` values (a metric not defined) must agree.
    dt, dt_check : float
        Their steps [s].
    verdicts : sequence of str
        Names compared exactly (a flip makes the change infinite).
    floor : float
        Absolute floor of the denominator (metrics that are zero in both runs).
    floors : dict, optional
        Per-metric floors instead of ``floor`` (e.g. rates near zero relative to at least
        0.01 1/s).
    rtol : float
        Convergence threshold.

    Returns
    -------
    Convergence

    Examples
    --------
    >>> c = compare_metrics({"rms": 1.0, "diverged": False}, {"rms": 1.004, "diverged": False},
    ...                     dt=5e-4, dt_check=1e-3)
    >>> round(c.max_relative_change, 6), c.converged
    (0.003984, True)
    >>> compare_metrics({"rms": 1.0}, {"rms": 1.1}, dt=5e-4, dt_check=1e-3).converged
    False
    >>> compare_metrics({"rate": 0.001}, {"rate": 0.002}, dt=5e-4, dt_check=1e-3,
    ...                 floors={"rate": 0.01}).max_relative_change     # 0.001 / 0.01
    0.1
    >>> compare_metrics({"sat": float("nan")}, {"sat": float("nan")}, dt=5e-4,
    ...                 dt_check=1e-3).converged       # both undefined: they agree
    True
    """
    changes = {}
    for k, a in metrics.items():
        b = check.get(k)
        if k in verdicts:
            changes[k] = 0.0 if bool(a) == bool(b) else float("inf")
            continue
        if a is None or b is None:
            changes[k] = 0.0 if a is None and b is None else float("inf")
            continue
        a, b = float(a), float(b)
        if not (np.isfinite(a) and np.isfinite(b)):
            same = a == b or (np.isnan(a) and np.isnan(b))     # inf = inf, NaN = NaN
            changes[k] = 0.0 if same else float("inf")
            continue
        changes[k] = abs(b - a) / max(abs(a), abs(b), (floors or {}).get(k, floor))
    mrc = max(changes.values()) if changes else 0.0
    return Convergence(dt=float(dt), dt_check=float(dt_check), max_relative_change=mrc,
                       changes=changes, converged=bool(mrc <= rtol), rtol=rtol)


def not_converged_label(conv: Convergence | None) -> str:
    """``""`` for a converged (or unchecked) result, else a label for tables and figures.

    Parameters
    ----------
    conv : Convergence or None

    Returns
    -------
    str

    Examples
    --------
    >>> not_converged_label(Convergence(5e-4, 1e-3, 0.05, converged=False))
    'NOT CONVERGED (5.0 % change against 2 dt)'
    >>> not_converged_label(None)
    ''
    """
    if conv is None or conv.converged:
        return ""
    mrc = conv.max_relative_change
    how = f"{100 * mrc:.1f} % change" if np.isfinite(mrc) else "verdict changes"
    ratio = conv.dt_check / conv.dt
    at = "2 dt" if abs(ratio - 2) < 1e-9 else f"dt={conv.dt_check:.3g} s"
    return f"NOT CONVERGED ({how} against {at})"
