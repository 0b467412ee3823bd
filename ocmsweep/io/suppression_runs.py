"""HDF5 of the flutter-suppression runs (Figs. 12-14): one group per run, each with its own
``time`` dimension scale (open with ``xarray.open_dataset(path, group="adaptive")``)."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from .hdf5 import atomic_path, write_common_attrs, write_scale, write_variable

__all__ = ["write_suppression_runs"]


def write_suppression_runs(path, *, name: str, config_yaml: str, cases, summary: dict,
                           transient_map=None) -> Path:
    """Write the runs (:class:`ocmsweep.suppression.runs.CaseResult`) and an optional
    :class:`ocmsweep.suppression.runs.TransientMap` atomically (temp file + rename).

    Parameters
    ----------
    path : str or Path
        Target ``.h5`` file.
    name, config_yaml : str
        Scenario name and resolved config (stored as attributes).
    cases : sequence of CaseResult
        One group per run.
    summary : dict
        JSON-ready summary (``summary_json`` attribute).
    transient_map : TransientMap, optional
        Stored in group ``transient_map``.

    Examples
    --------
    >>> write_suppression_runs("out/g_runs.h5", name="g", config_yaml="", cases=cases,
    ...                        summary={})                                  # doctest: +SKIP
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            write_common_attrs(f, "flutter_suppression_runs", name, config_yaml)
            f.attrs["summary_json"] = json.dumps(summary, allow_nan=False)
            for c in cases:
                g = f.create_group(c.name)
                g.attrs["diverged"] = int(c.diverged)
                g.attrs["accel_rms_last_window"] = c.accel_rms
                g.attrs["max_flap_command_deg"] = c.max_flap_command_deg
                g.attrs["saturated_fraction"] = c.saturated_fraction
                g.attrs["least_damped_elastic_pole_re"] = c.least_damped_elastic_pole.real
                g.attrs["least_damped_elastic_pole_im"] = c.least_damped_elastic_pole.imag
                g.attrs["growth_rate"] = c.growth_rate
                if c.gain_drift is not None:
                    g.attrs["gain_drift_last_window"] = c.gain_drift
                g.attrs["dt"] = c.dt
                if c.convergence is not None:
                    g.attrs["dt_check"] = c.convergence.dt_check
                    g.attrs["max_relative_change"] = c.convergence.max_relative_change
                    g.attrs["converged"] = int(c.convergence.converged)
                r = c.run
                if r is None:
                    continue
                write_scale(g, "time", r.t, "s", "time")
                write_scale(g, "input", np.array(["elevator", "u1", "delta2", "delta3",
                                                  "delta4"]), "1", "plant input")
                write_scale(g, "sensor", np.array(["accel_fwd", "accel_aft"]), "1",
                            "accelerometer")
                write_variable(g, "gamma", r.gamma, ["time"], "rad", "flight path angle")
                write_variable(g, "gamma_c", r.gamma_c, ["time"], "rad", "command")
                write_variable(g, "gamma_ref", r.gamma_ref, ["time"], "rad",
                               "reference-model gamma")
                write_variable(g, "accel", r.accel, ["time", "sensor"], "m/s^2",
                               "vertical acceleration")
                write_variable(g, "u_cmd", r.u_cmd, ["time", "input"], "rad",
                               "commanded input", description="Eq. (33) channels, before limits")
                write_variable(g, "u_applied", r.u_applied, ["time", "input"], "rad",
                               "applied input", description="after the Eq. (33) limits")
                write_variable(g, "K_x_norm", r.K_x_norm, ["time"], "1", "||K_x||_F")
            if transient_map is not None:
                g = f.create_group("transient_map")
                write_scale(g, "gamma_scale", transient_map.gamma_scale, "1",
                            "Gamma_x scale", description="multiplies the paper's Gamma_x")
                write_scale(g, "nu_x", transient_map.nu_x, "1", "nu_x")
                rms = np.where(np.isfinite(transient_map.accel_rms), transient_map.accel_rms,
                               np.nan)
                write_variable(g, "accel_rms", rms, ["gamma_scale", "nu_x"], "m/s^2",
                               "accel RMS, last window", description="NaN where diverged")
                write_variable(g, "diverged", transient_map.diverged.astype(np.int8),
                               ["gamma_scale", "nu_x"], "1", "diverged",
                               flag_values=np.array([0, 1], dtype=np.int8),
                               flag_meanings="bounded diverged")
                g.attrs["reference_rms"] = transient_map.reference_rms
    return path
