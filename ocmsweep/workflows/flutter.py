"""``ocmsweep flutter``: open-loop flutter boundaries of the built-in ASE models (Fig. 11)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..config.spec import Config, RangeAxis, config_to_yaml, load_config
from ..sweeps.flutter import AircraftFlutterResult, run_flutter
from ..io.hdf5 import config_hash, ensure_out_dir, write_flutter
from ..sweeps.resumable import make_backend, run_resumable, write_then_summary

__all__ = ["FlutterRun", "flutter", "flutter_summary"]


@dataclass(frozen=True)
class FlutterRun:
    result: object
    summary: dict
    h5_path: Path
    png_paths: list = field(default_factory=list)


def flutter(*, config, out_dir="results", jobs: int = 2, plot: bool = True,
            backend: str = "loky", scheduler: Optional[str] = None,
            chunk_size: Optional[int] = None, resume: bool = False,
            progress: Optional[Callable[[int, int], None]] = None) -> FlutterRun:
    """Flutter Mach per altitude (aircraft) or flutter speed (wing); writes
    ``<name>_flutter.h5`` and ``<name>_flutter.png``.

    ``backend``, ``scheduler``, ``chunk_size``, ``resume`` as for
    :func:`ocmsweep.workflows.region.region` (the aircraft map runs one altitude per item).
    """
    cfg = config if isinstance(config, Config) else load_config(config)
    be = make_backend(backend, jobs, scheduler, chunk_size)
    out = ensure_out_dir(out_dir)
    h5 = out / f"{cfg.name}_flutter.h5"
    n = 1
    if cfg.flutter is not None and cfg.flutter.altitude_ft is not None:
        alt = cfg.flutter.altitude_ft
        n = alt.num if isinstance(alt, RangeAxis) else max(1, len(alt))
    result, summary = run_resumable(
        h5=h5, digest=config_hash(config_to_yaml(cfg)), n_items=n, backend=be,
        chunk_size=chunk_size, resume=resume, command="flutter",
        compute=lambda done, save, size: run_flutter(cfg, backend=be, chunk_size=size,
                                                     completed=done, on_chunk=save,
                                                     progress=progress),
        finish=lambda r: write_then_summary(write_flutter, r, h5, flutter_summary(r)))
    if result is None:
        return FlutterRun(result=None, summary=summary, h5_path=h5)
    pngs = []
    if plot:
        from ..plots.figures import flutter_figure, save_figure
        pngs.append(save_figure(flutter_figure(result), out / f"{cfg.name}_flutter.png"))
    return FlutterRun(result=result, summary=summary, h5_path=h5, png_paths=pngs)


def flutter_summary(result) -> dict:
    """JSON-ready summary; ``null`` where no flutter/divergence lies in the searched range."""
    if isinstance(result, AircraftFlutterResult):
        rows = []
        for k, n in enumerate(result.n_modes.values):
            for h, m, w in zip(result.altitude.values, result.flutter_mach[k], result.omega[k]):
                rows.append({"altitude_ft": float(h), "flutter_mach": _num(m), "omega": _num(w),
                             "n_modes": int(n)})
        return {"name": result.name, "boundary": rows}
    return {"name": result.name, "flutter_speed": result.flutter_speed,
            "flutter_omega": result.flutter_omega, "divergence_speed": result.divergence_speed,
            "density": result.density}


def _num(v):
    v = float(v)
    return None if not np.isfinite(v) else v
