"""HDF5 file of ``ocmsweep tune``: robust set, worst cases per candidate, recommendation.

The file holds exactly the declared variables of
:func:`~ocmsweep.io.declarations_tune.tune_data` (every axis a dimension scale with ``units``,
a short ``long_name`` and a ``description``; flags with ``flag_values``/``flag_meanings``;
booleans as ``int8`` with ``dtype = "bool"``), the common attributes (``config_yaml``,
``version_<package>``, …) and ``summary_json``; it is written to a temporary file and
renamed.  ``xarray.open_dataset`` opens it at its root; ``ocm.open`` gives back the study.
"""

from __future__ import annotations

from pathlib import Path

from ..sweeps.tune import TuneResult
from .declarations_tune import tune_data
from .hdf5 import write_declared

__all__ = ["write_tune"]


def write_tune(result: TuneResult, path, *, summary: dict | None = None) -> Path:
    """Write a tune run to ``path`` (HDF5) atomically.

    Over ``nu`` (the candidates): ``s`` (Eq. 17), ``robust_stable``, ``worst_delay_margin``
    [s] (Eq. 22, minimum over the box) with ``worst_delay_margin_status``,
    ``worst_tracking``, ``tracking_nominal`` with ``nominal_stable``, ``pareto``,
    ``delay_source``, ``n_evaluations`` and, over (``nu``, ``perturbation``),
    ``delay_worst_delta`` and ``tracking_worst_delta``.  The box: ``perturbation_free``,
    ``perturbation_lower``, ``perturbation_upper``.  The robust set: ``robust_nu_stable`` and
    ``robust_s_stable`` (``interval``, ``bound``; NaN padded past ``n_robust_nu`` /
    ``n_robust_s``), its ends ``boundary_nu``, ``boundary_s``, ``boundary_worst_delta``,
    ``boundary_side``, ``boundary_source`` and ``boundary_stage_nu`` with
    ``boundary_stage_found``; ``pareto_index``.  Scalars ``has_best``, ``best_*``,
    ``has_verification``, ``verification_*``, ``requirement_satisfied``,
    ``requirement_n_satisfying``.  Attributes: the common ones, ``mode``, ``objective``,
    ``free_axes``, ``nu_y`` (fixed ``nu_y`` only), ``search_*``, ``requirement_*``,
    ``verification_note`` and ``summary_json``.  See :mod:`ocmsweep.io.declarations_tune`.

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

    Raises
    ------
    ConfigError
        If ``path`` cannot be written (key ``--out``).
    ValueError
        If ``summary`` holds NaN or ±∞ (strict JSON); nothing is written.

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
    ...         print(f["boundary_worst_delta"][0].tolist(), str(f.attrs["kind"]))
    [1, 1, 0] s
    [0.1, 0.0, -0.05, 0.0] tune
    """
    return write_declared(tune_data(result), path, summary=summary)
