"""HDF5 files of the time-domain commands (time series, verify tables, transient maps).

Same conventions as :mod:`ocmsweep.h5io`: every axis is a dimension scale with ``units`` and
``long_name``, flat attributes (``config_yaml``, ``version_<package>``, ``created_utc``), and
atomic writes (temporary file renamed into place).

* ``write_simulation``: one group per case, ``cases/<name>``, each with its own ``time``
  scale and ``x``, ``x_hat``, ``x_ref``, ``tracking_error`` (e = x_ref - x̂), ``output`` (y),
  ``input`` (commanded u), ``input_applied``, ``K_x``, ``K_y``; open one case with
  ``xarray.open_dataset(path, engine="h5netcdf", group="cases/<name>")``.
* ``write_transient``: the metrics over (``tau``, ``gamma_scale``, ``nu``).
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from .hdf5 import _common_attrs, _data, _scale, atomic_path
from ..sweeps.simulation import TRANSIENT_METRICS, ResolvedRun, TransientResult
from ..core.simulate import SimulationResult

__all__ = ["write_simulation", "write_transient"]


def write_simulation(name: str, config_yaml: str, runs: list[ResolvedRun],
                     results: list[SimulationResult], path, *, summary: dict | None = None) -> Path:
    """Write the time series of every case to ``path`` (HDF5) atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            _common_attrs(f, "simulation", name, config_yaml)
            if summary is not None:
                f.attrs["summary_json"] = json.dumps(summary, allow_nan=False)
            root = f.create_group("cases")
            for run, res in zip(runs, results):
                _write_case(root.create_group(run.name), run, res)
    return path


def _write_case(g, run: ResolvedRun, res: SimulationResult):
    n_p = res.x.shape[2]
    n, p, m = res.x_hat.shape[2], res.y.shape[2], res.u.shape[2]
    _scale(g, "time", res.t, "s", "time")
    _scale(g, "plant_state", np.arange(n_p), "1", "index of a plant state")
    _scale(g, "model_state", np.arange(n), "1", "index of a controller-model state")
    _scale(g, "output_channel", np.arange(p), "1", "index of an output")
    _scale(g, "input_channel", np.arange(m), "1", "index of an input")
    _data(g, "x", res.x[0], ["time", "plant_state"], "1", "plant state (Eq. 1)")
    _data(g, "x_hat", res.x_hat[0], ["time", "model_state"], "1", "observer state (Eq. 2)")
    _data(g, "x_ref", res.x_ref[0], ["time", "model_state"], "1", "reference-model state (Eq. 4)")
    _data(g, "tracking_error", res.e[0], ["time", "model_state"], "1", "e = x_ref - x_hat")
    _data(g, "output", res.y[0], ["time", "output_channel"], "1", "plant output y")
    _data(g, "input", res.u[0], ["time", "input_channel"], "1", "commanded input u (Eq. 5)")
    _data(g, "input_applied", res.u_applied[0], ["time", "input_channel"], "1",
          "input reaching the plant, lim(u(t - tau))")
    _data(g, "K_x", res.K_x[0], ["time", "input_channel", "model_state"], "1",
          "adaptive gain K_x (Eq. 6)")
    _data(g, "K_y", res.K_y[0], ["time", "input_channel", "output_channel"], "1",
          "adaptive gain K_y (Eq. 7)")
    _data(g, "state_norm", res.state_norm[0], ["time"], "1", "|[x; x_hat]|")
    a = g.attrs
    for k in ("nu_x", "nu_y", "tau", "gamma_scale", "gamma_x_norm", "gamma_y_norm", "t_final"):
        a[k] = float(run.params[k])
    a["rho"] = float("inf") if run.params["rho"] is None else float(run.params["rho"])
    a["perturbation_json"] = json.dumps(run.params["perturbation"])
    a["dt"] = float(res.dt)
    a["n_steps"] = int(res.n_steps)
    a["growth_rate"] = float(res.growth_rate[0])
    a["max_abs_output"] = float(res.max_abs_output[0])
    a["final_gain_norm"] = float(res.final_gain_norm[0])
    a["diverged"] = int(res.diverged[0])
    a["diverged_time"] = float(res.diverged_time[0])
    a["diverged_norm"] = float(res.diverged_norm[0])
    a["frozen_abscissa"] = float(res.frozen_abscissa[0])
    a["frozen_eigenvalues_real"] = res.frozen_eigenvalues[0].real
    a["frozen_eigenvalues_imag"] = res.frozen_eigenvalues[0].imag


def write_transient(result: TransientResult, path, *, summary: dict | None = None) -> Path:
    """Write a transient map to ``path`` (HDF5) atomically: metrics over (tau, gamma_scale, nu)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            _common_attrs(f, "transient", result.name, result.config_yaml)
            f.attrs["settling_fraction"] = result.settling_fraction
            f.attrs["activity_frequency_hz"] = result.activity_frequency
            f.attrs["n_batches"] = result.n_batches
            if summary is not None:
                f.attrs["summary_json"] = json.dumps(summary, allow_nan=False)
            _scale(f, "tau", result.tau, "s", "input delay tau at plant and observer inputs")
            _scale(f, "gamma_scale", result.gamma_scale, "1", "factor on Gamma_x and Gamma_y")
            _scale(f, "nu", result.nu, "1", "OCM parameter nu = nu_x = nu_y (0: MRAC)")
            dims = ["tau", "gamma_scale", "nu"]
            for k, (units, long_name) in TRANSIENT_METRICS.items():
                v = result.metrics[k]
                if k == "diverged":
                    v = v.astype(np.int8)
                _data(f, k, v, dims, units, long_name)
    return path
