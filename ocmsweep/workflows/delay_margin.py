"""``ocmsweep delay-margin``: time-delay margins of A_cl∞ versus ν (Section III.A.1)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..config.spec import Config, config_to_yaml, load_config, resolve_axes
from ..sweeps.delay import DelayResult, run_delay
from ..io.hdf5 import config_hash, ensure_out_dir, write_delay
from ..sweeps.region import scenario_grid
from ..sweeps.resumable import make_backend, run_resumable, write_then_summary

__all__ = ["DelayRun", "delay_margin", "delay_summary"]


@dataclass(frozen=True)
class DelayRun:
    """What :func:`delay_margin` computed and wrote (``result`` None: resumed, complete)."""

    result: Optional[DelayResult]
    summary: dict
    h5_path: Optional[Path]
    png_paths: list = field(default_factory=list)


def delay_margin(*, config, nu: Optional[list] = None, out_dir="results", jobs: int = 2,
                 plot: bool = True, write: bool = True, method: Optional[str] = None,
                 backend: str = "loky", scheduler: Optional[str] = None,
                 chunk_size: Optional[int] = None, resume: bool = False,
                 progress: Optional[Callable[[int, int], None]] = None) -> DelayRun:
    """Delay margins t_d [s] and crossing frequencies ω [rad/s] over ν.

    Parameters
    ----------
    config : str, Path or Config
    nu : list of float, optional
        Evaluate only these diagonal points (``--nu``); nothing is written then.
    out_dir : str or Path
        Output directory for ``<name>_delay.h5`` and ``<name>_delay.png``.
    jobs : int
        Local worker processes for the scenarios.
    plot, write : bool
        Write the plot / the HDF5 file.
    method : str, optional
        Overrides ``delay.method`` (``--method``).
    backend, scheduler, chunk_size, resume
        As :func:`ocmsweep.workflows.region.region`.
    """
    cfg = config if isinstance(config, Config) else load_config(config)
    be = make_backend(backend, jobs, scheduler, chunk_size)
    if nu is not None or not write:
        result = run_delay(cfg, nu=nu, backend=be, method=method, progress=progress)
        return DelayRun(result=result, summary=delay_summary(result), h5_path=None)
    out = ensure_out_dir(out_dir)
    h5 = out / f"{cfg.name}_delay.h5"
    n = len(scenario_grid(resolve_axes(cfg)[0]))
    cfg_m = cfg.model_copy(deep=True)
    if method is not None:
        cfg_m.delay.method = method            # part of the resolved config (and its hash)
    result, summary = run_resumable(
        h5=h5, digest=config_hash(config_to_yaml(cfg_m)), n_items=n, backend=be,
        chunk_size=chunk_size, resume=resume, command="delay-margin",
        compute=lambda done, save, size: run_delay(cfg_m, backend=be, method=method,
                                                   chunk_size=size, completed=done,
                                                   on_chunk=save, progress=progress),
        finish=lambda r: write_then_summary(write_delay, r, h5, delay_summary(r)))
    if result is None:
        return DelayRun(result=None, summary=summary, h5_path=h5)
    pngs = []
    if plot and len(result.nu_axes) == 1:
        from ..plots.figures import delay_figure, save_figure
        pngs.append(save_figure(delay_figure(result, tau_bounds=cfg.delay.tau_bounds),
                                out / f"{cfg.name}_delay.png"))
    return DelayRun(result=result, summary=summary, h5_path=h5, png_paths=pngs)


def delay_summary(result: DelayResult) -> dict:
    """JSON-ready: one entry per (scenario, ν point); ``null`` stands for +inf."""
    points = []
    for sc in result.scenarios:
        if len(result.nu_axes) == 1:
            nu = result.nu_axes[0].values
            nxs, nys = nu, (nu if result.points is None else result.points[:, 1])
            if result.points is not None:
                nxs = result.points[:, 0]
        else:
            NX, NY = np.meshgrid(result.nu_axes[0].values, result.nu_axes[1].values, indexing="ij")
            nxs, nys = NX.ravel(), NY.ravel()
        for nx, ny, tau, om, st in zip(nxs, nys, sc.tau.ravel(), sc.omega.ravel(), sc.status.ravel()):
            points.append({"nu_x": _num(nx), "nu_y": _num(ny),
                           "params": {k: _num(v) for k, v in sc.params.items()},
                           "delay_margin": _num(tau), "omega": _num(om), "status": str(st)})
    return {"name": result.name, "delay_at": result.at, "points": points}


def _num(v):
    v = float(v)
    if np.isnan(v):
        return None
    return None if np.isinf(v) else v
