"""HDF5 files of the time-domain commands (time series, verify tables, transient maps).

Same conventions as :mod:`ocmsweep.io.hdf5`: every axis is a dimension scale with ``units``,
a short ``long_name`` and a ``description``; integer axes are integers; flat attributes (``config_yaml``, ``version_<package>``, ``created_utc``), and
atomic writes (temporary file renamed into place).

* ``write_simulation``: at the root, one row per case over the coordinate ``case`` (the
  outcomes: ``growth_rate``, ``diverged``, ``nu_x``, …; ``xarray.open_dataset(path)`` shows
  it); one group per case, ``cases/<name>``, each with its own ``time`` scale and ``x``,
  ``x_hat``, ``x_ref``, ``e`` (e = x_ref - x̂), ``y``, ``u`` (commanded), ``u_applied``,
  ``K_x``, ``K_y``; open one case with ``xarray.open_dataset(path, group="cases/<name>")``.
  The variables are declared once in :mod:`ocmsweep.io.declarations`.
* ``write_transient``: the metrics over (``tau``, ``gamma_scale``, ``nu``).
* ``write_verify``: the comparisons of ``verify`` over ``comparison``, the searched boundaries
  over ``search``, the skipped delay points over ``skipped``
  (:func:`~ocmsweep.io.declarations.verify_data`).
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py

from .declarations import case_data, simulation_data, transient_data, verify_data
from .hdf5 import atomic_path, write_declared, write_result_data
from ..sweeps.simulation import ResolvedRun, TransientResult, VerifyResult
from ..core.simulate import SimulationResult

__all__ = ["write_simulation", "write_transient", "write_verify"]


def write_simulation(name: str, config_yaml: str, runs: list[ResolvedRun],
                     results: list[SimulationResult], path, *, summary: dict | None = None) -> Path:
    """Write the time series of every case to ``path`` (HDF5) atomically.

    At the root, one row per case over the coordinate ``case``
    (:func:`~ocmsweep.io.declarations.simulation_data`).  One group ``cases/<run name>`` per
    case (:func:`~ocmsweep.io.declarations.case_data`) with its own ``time`` [s] scale and the
    index scales ``plant_state``, ``model_state``, ``output_channel``, ``input_channel``;
    datasets ``x`` (Eq. 1), ``x_hat`` (Eq. 2), ``x_ref`` (Eq. 4), ``e``, ``y``, ``u``
    (commanded, Eq. 5), ``u_applied``, ``K_x`` (Eq. 6), ``K_y`` (Eq. 7) and ``state_norm``; the case's parameters (``nu_x``, ``nu_y``, ``tau`` [s], ``rho``,
    ``gamma_scale``, …) and outcome (``growth_rate`` [1/s], ``diverged``,
    ``frozen_abscissa`` [1/s], …) as group attributes.  Only the first batch member of
    each result is written.

    Parameters
    ----------
    name : str
        Config name (file attribute ``name`` and the title).
    config_yaml : str
        Resolved config as YAML text (file attribute ``config_yaml``).
    runs : list of ResolvedRun
        The cases (:func:`~ocmsweep.sweeps.simulation.resolve_cases`); their names must be
        distinct (they name the groups).
    results : list of SimulationResult
        The simulations of ``runs``, in the same order
        (:func:`~ocmsweep.sweeps.simulation.run_cases`); as many as ``runs``.
    path : str or Path
        Target ``.h5`` file (replaced atomically, see :func:`~ocmsweep.io.hdf5.atomic_path`).
    summary : dict, optional
        The command's JSON summary, stored as the file attribute ``summary_json``.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ConfigError
        If ``path`` cannot be written (key ``--out``).
    ValueError
        If ``summary`` holds NaN or ±∞ (strict JSON), two runs share a name, or ``runs``
        and ``results`` differ in length; nothing is written.

    Examples
    --------
    The scalar system of Eqs. (19)-(20): a baseline (Γ = 0) case and OCM ν = 1, 1 s each:

    >>> import pathlib, tempfile, h5py
    >>> from ocmsweep.config.spec import config_to_yaml, parse_config
    >>> from ocmsweep.sweeps.simulation import resolve_cases, run_cases
    >>> cfg = parse_config({"name": "scalar_sim",
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"defaults": {"gamma_x": 100.0, "gamma_y": 100.0, "x0": [1.0],
    ...                                 "t_final": 1.0},
    ...                    "cases": [{"name": "lqg", "gamma_x": 0.0, "gamma_y": 0.0},
    ...                              {"name": "ocm", "nu": 1.0}]}})
    >>> runs = resolve_cases(cfg)
    >>> results = run_cases(runs)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_simulation(cfg.name, config_to_yaml(cfg), runs, results,
    ...                          pathlib.Path(d) / "sim.h5")
    ...     with h5py.File(p) as f:
    ...         g = f["cases/ocm"]
    ...         print(sorted(f["cases"]), g["x"].shape, [dim[0].name for dim in g["x"].dims])
    ...         print(g.attrs["nu_x"], g.attrs["diverged"], g["time"][-1])
    ...         print(f["case"].asstr()[()].tolist(), f["diverged"][()].tolist())
    ['lqg', 'ocm'] (101, 1) ['/cases/ocm/time', '/cases/ocm/plant_state']
    1.0 0 1.0
    ['lqg', 'ocm'] [0, 0]
    """
    path = Path(path)
    if len(runs) != len(results):
        raise ValueError(f"{len(runs)} runs but {len(results)} results")
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            if summary is not None:
                f.attrs["summary_json"] = json.dumps(summary, allow_nan=False)
            write_result_data(f, simulation_data(name, config_yaml, runs, results))
            root = f.create_group("cases")
            for run, res in zip(runs, results):
                case_data(run, res).write(root.create_group(run.name))
    return path


def write_transient(result: TransientResult, path, *, summary: dict | None = None) -> Path:
    """Write a transient map to ``path`` (HDF5) atomically: metrics over (tau, gamma_scale, nu).

    Scales ``tau`` [s], ``gamma_scale`` and ``nu`` (``nu = nu_x = nu_y``, 0: MRAC); one
    dataset per metric of :data:`~ocmsweep.sweeps.simulation.TRANSIENT_METRICS` over
    (``tau``, ``gamma_scale``, ``nu``) with its units and description (``diverged`` and
    ``settled`` as booleans: :func:`~ocmsweep.io.declarations.transient_data`); file attributes ``settling_fraction``, ``activity_frequency_hz``,
    ``n_batches``, ``summary_json`` and those of :func:`~ocmsweep.io.hdf5.write_common_attrs`.

    Parameters
    ----------
    result : TransientResult
        The transient map (:func:`~ocmsweep.sweeps.simulation.run_transient`).
    path : str or Path
        Target ``.h5`` file (replaced atomically, see :func:`~ocmsweep.io.hdf5.atomic_path`).
    summary : dict, optional
        The command's JSON summary, stored as the file attribute ``summary_json``.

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
    >>> from ocmsweep.sweeps.simulation import run_transient
    >>> cfg = parse_config({"name": "scalar_transient",
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "transient": {"run": {"gamma_x": 100.0, "gamma_y": 100.0, "x0": [1.0],
    ...                           "t_final": 1.0},
    ...                   "nu": [0.0, 1.0], "gamma_scale": [0.5, 1.0], "tau": [0.0]}})
    >>> result = run_transient(cfg, jobs=1)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with h5py.File(write_transient(result, pathlib.Path(d) / "t.h5")) as f:
    ...         ds = f["settling_time"]
    ...         print(ds.shape, [dim[0].name for dim in ds.dims], str(ds.attrs["units"]))
    ...         print(f["diverged"][()].tolist())
    (1, 2, 2) ['/tau', '/gamma_scale', '/nu'] s
    [[[0, 0], [0, 0]]]
    """
    return write_declared(transient_data(result), path, summary=summary)


def write_verify(result: VerifyResult, path, *, summary: dict | None = None) -> Path:
    """Write a verify result to ``path`` (HDF5) atomically (temporary file renamed into place).

    The variables of :func:`~ocmsweep.io.declarations.verify_data`: per comparison (scale
    ``comparison``) the values, prediction, measured and frozen-loop verdicts (flags) and the
    step check; per searched boundary (scale ``search``) the simulated bracket; per skipped
    delay point (scale ``skipped``) its status.  File attributes ``tolerance``, ``n_failed``,
    ``n_not_converged``, ``summary_json`` and those of
    :func:`~ocmsweep.io.hdf5.write_common_attrs`.

    Parameters
    ----------
    result : VerifyResult
        From :func:`~ocmsweep.sweeps.simulation.run_verify`.
    path : str or Path
        Target ``.h5`` file (replaced atomically, see :func:`~ocmsweep.io.hdf5.atomic_path`).
    summary : dict, optional
        The command's JSON summary, stored as the file attribute ``summary_json``.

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
    >>> from ocmsweep.sweeps.simulation import run_verify
    >>> cfg = parse_config({"name": "v", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "verify": {"run": {"gamma_x": 1.0e4, "gamma_y": 1.0e4, "x0": [1.0], "t_final": 2.0},
    ...                "tau_at_nu": [1.0], "search": {"enabled": False}}})
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with h5py.File(write_verify(run_verify(cfg, jobs=1), pathlib.Path(d) / "v.h5")) as f:
    ...         print(f["verdict"][()].tolist(), str(f["verdict"].attrs["flag_meanings"]))
    [0, 0] agrees conservative failed
    """
    return write_declared(verify_data(result), path, summary=summary)
