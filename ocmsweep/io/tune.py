"""HDF5 file of ``ocmsweep tune``: robust set, worst cases per candidate, recommendation.

Same conventions as :mod:`ocmsweep.io.hdf5`: every axis is a dimension scale with ``units``,
a short ``long_name`` and a ``description``; flags are integers with ``flag_values`` and
``flag_meanings``; flat file attributes (``config_yaml``, ``version_<package>``, the
recommendation and the search record); written to a temporary file and renamed.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from ..core.robust import PERTURBATION_NAMES
from ..sweeps.tune import TuneResult
from .hdf5 import BOUND_LABELS, atomic_path, write_common_attrs, write_scale, write_variable

__all__ = ["write_tune"]


def write_tune(result: TuneResult, path, *, summary: dict | None = None) -> Path:
    """Write a tune run to ``path`` (HDF5) atomically.

    Scales ``nu`` (the candidates), ``perturbation`` (``delta_A`` … ``delta_D``),
    ``interval``, ``bound``, ``boundary`` and ``pareto_point``.  Over ``nu``:
    ``worst_delay_margin`` [s] (Eq. 22, minimum over the box), ``worst_tracking`` and
    ``tracking_nominal`` [1], ``robust_stable`` (flag), ``s`` [1] (Eq. 17) and, over
    (``nu``, ``perturbation``), ``delay_worst_delta`` and ``tracking_worst_delta``.  The
    robust set: ``robust_nu_stable`` and ``robust_s_stable`` (``interval``, ``bound``; NaN
    padded, ``inf`` unbounded), its ends ``boundary_nu`` with ``boundary_worst_delta`` and
    ``boundary_side``; ``pareto_index`` (indices into ``nu``).  File attributes: see
    :func:`~ocmsweep.io.hdf5.write_common_attrs`, plus ``best_*``, ``requirement_*``,
    ``verification_*``, ``search_*`` and ``summary_json``.

    Parameters
    ----------
    result : TuneResult
        From :func:`ocmsweep.sweeps.tune.run_tune`.
    path : str or Path
        Target ``.h5`` file (replaced atomically).
    summary : dict, optional
        The command's JSON summary (attribute ``summary_json``).

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> import pathlib, tempfile, h5py
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.tune import run_tune
    >>> cfg = parse_config({"name": "t",             # Eq. (29), delta_A in [0, 0.1]
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              "nu": [0.1, 1.0, 2.0], "search": {"audit": 4}}})
    >>> r = run_tune(cfg, jobs=1)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with h5py.File(write_tune(r, pathlib.Path(d) / "t.h5")) as f:
    ...         print(f["robust_stable"][()].tolist(), str(f["worst_delay_margin"].attrs["units"]))
    ...         print(f["boundary_worst_delta"][0].tolist())
    [1, 1, 0] s
    [0.1, 0.0, -0.05, 0.0]
    """
    path = Path(path)
    r = result
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            write_common_attrs(f, "tune", r.name, r.config_yaml)
            if summary is not None:
                f.attrs["summary_json"] = json.dumps(summary, allow_nan=False)
            f.attrs["mode"] = r.mode
            f.attrs["nu_y"] = np.nan if r.nu_y is None else float(r.nu_y)
            f.attrs["objective"] = r.objective
            f.attrs["free_axes"] = ",".join(r.box.names)
            rb = r.robust
            for k, v in (("search_grid", rb.grid), ("search_evaluations", rb.n_evaluations),
                         ("search_grid_points", rb.n_grid), ("search_audit_points", rb.n_audit),
                         ("search_audit_changed", int(rb.audit_changed)),
                         ("search_rounds", rb.rounds)):
                f.attrs[k] = int(v)
            b = r.best
            f.attrs["has_best"] = int(b is not None)
            if b is not None:
                for k in ("nu", "s", "delay_margin", "tracking", "worst_abscissa",
                          "boundary_ratio"):
                    f.attrs[f"best_{k}"] = float(getattr(b, k))
                f.attrs["best_refined"] = int(b.refined)
                for n in PERTURBATION_NAMES:
                    f.attrs[f"best_worst_{n}"] = float(b.worst_delta[n])
            q = r.requirement
            f.attrs["requirement_delay_margin"] = np.nan if q.delay_margin is None else q.delay_margin
            f.attrs["requirement_tracking"] = np.nan if q.tracking is None else q.tracking
            f.attrs["requirement_satisfied"] = int(q.satisfied)
            f.attrs["requirement_message"] = q.message
            v = r.verification
            f.attrs["has_verification"] = int(v is not None)
            if v is not None:
                for k in ("nu", "tau", "predicted_abscissa", "growth_rate", "t_final"):
                    f.attrs[f"verification_{k}"] = float(getattr(v, k))
                for k in ("predicted_stable", "measured_stable", "diverged"):
                    f.attrs[f"verification_{k}"] = int(getattr(v, k))
                f.attrs["verification_verdict"] = v.verdict
            else:
                f.attrs["verification_note"] = r.verification_note

            write_scale(f, "nu", r.nu, "1", "nu",
                        description={"diagonal": "candidate OCM parameter nu = nu_x = nu_y",
                                     "fixed_nu_y": f"candidate nu_x (nu_y = {r.nu_y:g})"
                                     if r.nu_y is not None else "",
                                     "no_K_y": "candidate nu_x (no K_y adaptation)"}[r.mode])
            write_scale(f, "perturbation", np.array(PERTURBATION_NAMES), "1", "perturbation",
                        description="relative perturbation of A, B, C, D (Section III.B)")
            write_variable(f, "s", r.array("s"), ["nu"], "1", "s",
                           description="s = 1/nu_x + 1/nu_y of each candidate (Eq. 17)")
            write_variable(f, "worst_delay_margin", r.array("delay_margin"), ["nu"], "s",
                           "worst-case t_d",
                           description="minimum over the box of the delay margin of A_cl_inf "
                                       "(Eq. 22); 0 outside the robust stable set, inf: any delay")
            write_variable(f, "worst_tracking", r.array("tracking"), ["nu"], "1",
                           "worst-case tracking",
                           description="maximum over the box of ||T_r->e||_2 / ||T_r->y_ref||_2 "
                                       "(e = y_ref - y); inf outside the robust stable set")
            write_variable(f, "tracking_nominal", r.array("tracking_nominal"), ["nu"], "1",
                           "nominal tracking",
                           description="the tracking measure on the nominal plant "
                                       "(plant.perturbation)")
            write_variable(f, "robust_stable", r.array("robust_stable").astype(np.int8), ["nu"],
                           "1", "robust stable",
                           description="1 where A_cl_inf is stable at every evaluated delta",
                           flag_values=np.array([0, 1], dtype=np.int8),
                           flag_meanings="unstable_somewhere robustly_stable")
            write_variable(f, "delay_worst_delta", r.delta_array("delay_delta"),
                           ["nu", "perturbation"], "1", "worst delta for t_d",
                           description="the perturbation attaining the worst-case t_d")
            write_variable(f, "tracking_worst_delta", r.delta_array("tracking_delta"),
                           ["nu", "perturbation"], "1", "worst delta for tracking",
                           description="the perturbation attaining the worst-case tracking")

            n_iv = max(len(r.robust_nu), len(rb.intervals), 1)
            write_scale(f, "interval", np.arange(n_iv), "1", "interval",
                        description="index of a robust stable interval")
            write_scale(f, "bound", np.array(BOUND_LABELS), "1", "interval bound")
            write_variable(f, "robust_nu_stable", _pad(r.robust_nu, n_iv), ["interval", "bound"],
                           "1", "robust stable nu", description="intervals of nu stable for "
                           "every evaluated delta (NaN padded; inf: unbounded)")
            write_variable(f, "robust_s_stable", _pad(rb.intervals, n_iv), ["interval", "bound"],
                           "1", "robust stable s", description="the same set in s (Eq. 17)")
            nb = len(r.boundaries)
            write_scale(f, "boundary", np.arange(nb), "1", "boundary",
                        description="index of a finite end of the robust stable set")
            write_variable(f, "boundary_nu", np.array([x.nu for x in r.boundaries], float),
                           ["boundary"], "1", "boundary nu",
                           description="end of the robust stable set: the exact stability "
                                       "boundary at its worst delta")
            write_variable(f, "boundary_worst_delta",
                           np.array([[x.worst_delta[n] for n in PERTURBATION_NAMES]
                                     for x in r.boundaries], float).reshape(nb, 4),
                           ["boundary", "perturbation"], "1", "worst delta at the boundary")
            write_variable(f, "boundary_side",
                           np.array([0 if x.side == "lower" else 1 for x in r.boundaries],
                                    dtype=np.int8), ["boundary"], "1", "boundary side",
                           flag_values=np.array([0, 1], dtype=np.int8),
                           flag_meanings="lower upper")
            write_scale(f, "pareto_point", np.arange(len(r.pareto)), "1", "Pareto point",
                        description="index along the Pareto front (ascending nu)")
            write_variable(f, "pareto_index", np.array(r.pareto, dtype=np.int64),
                           ["pareto_point"], "1", "candidate index",
                           description="index into nu of each Pareto-optimal candidate "
                                       "(max worst-case t_d, min worst-case tracking)")
    return path


def _pad(iv, n):
    out = np.full((n, 2), np.nan)
    iv = np.asarray(iv, dtype=float).reshape(-1, 2)
    out[:len(iv)] = iv
    return out
