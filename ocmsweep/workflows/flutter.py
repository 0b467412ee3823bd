"""``ocmsweep flutter``: open-loop flutter boundaries of the built-in ASE models (Fig. 11)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

from ..defaults import JOBS, OUT_DIR
from ..config.spec import Config, RangeAxis, config_to_yaml, load_config
from ..config.limits import check_config_size
from ..errors import ConfigError
from ..sweeps.flutter import AircraftFlutterResult, run_flutter, validate_flutter
from ..io.declarations import AIRCRAFT_SUMMARY, WING_SUMMARY, flutter_data
from ..io.summary import summary_rows, summary_values
from ..io.tables import TableData, declared_column, num_text
from ..io.hdf5 import check_targets, config_hash, ensure_out_dir, write_flutter
from ..sweeps.resumable import make_backend, run_resumable, write_then_summary

__all__ = ["FlutterRun", "flutter", "flutter_summary", "flutter_tables"]


@dataclass(frozen=True)
class FlutterRun:
    result: object
    summary: dict
    h5_path: Path
    png_paths: list = field(default_factory=list)


def flutter(*, config, out_dir=OUT_DIR, jobs: int = JOBS, plot: bool = True,
            backend: str = "loky", scheduler: Optional[str] = None,
            chunk_size: Optional[int] = None, resume: bool = False,
            progress: Optional[Callable[[int, int], None]] = None,
            status: Optional[Callable[[str], None]] = None) -> FlutterRun:
    """Flutter Mach per altitude (aircraft) or flutter speed (wing); writes
    ``<name>_flutter.h5`` and ``<name>_flutter.png``.

    ``backend``, ``scheduler``, ``chunk_size``, ``resume`` as for
    :func:`ocmsweep.workflows.region.region` (the aircraft map runs one altitude per item).
    The computation is :func:`ocmsweep.sweeps.flutter.run_flutter`.

    Parameters
    ----------
    config : str, Path or Config
        YAML path or a validated config with ``model.builtin`` ``gtm_like`` or ``wing`` and a
        ``flutter`` section.
    out_dir : str or Path
        Output directory (created if missing, once the config is known to be valid).
    jobs : int
        Local worker processes (loky backend, >= 1; aircraft map only).
    plot : bool
        Also write ``<name>_flutter.png`` (Fig. 11 style map, or the wing's damping vs speed).
    backend : {"loky", "dask"}
        Where the altitudes run; ``dask`` only for the aircraft map.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of the dask scheduler (with ``backend="dask"``).
    chunk_size : int, optional
        Altitudes per chunk; each finished chunk is saved for ``resume``.
    resume : bool
        Continue an interrupted run from ``<name>_flutter.h5.partial/``; a complete file for
        this config is not recomputed (then ``result`` is ``None``).
    progress : callable, optional
        ``progress(done, total)`` in altitudes.
    status : callable, optional
        ``status(text)`` before writing and plotting.

    Returns
    -------
    FlutterRun
        ``result`` (:class:`~ocmsweep.sweeps.flutter.AircraftFlutterResult` or
        :class:`~ocmsweep.sweeps.flutter.WingFlutterResult`, ``None`` when resumed from a
        complete file), ``summary`` (:func:`flutter_summary`), ``h5_path``, ``png_paths``.

    Raises
    ------
    ConfigError
        For invalid input (see :func:`~ocmsweep.sweeps.flutter.validate_flutter`),
        ``--backend`` dask with a wing; nothing is written then.
    Interrupted
        On Ctrl-C (completed chunks kept for ``resume``).

    Examples
    --------
    The Goland wing at sea level (``configs/goland.yaml``; published flutter 137.2 m/s at
    70.7 rad/s, strip-theory codes 135-141 m/s):

    >>> import tempfile
    >>> run = flutter(config="configs/goland.yaml", out_dir=tempfile.mkdtemp(), plot=False)
    >>> run.h5_path.name, round(run.summary["flutter_speed"], 1)
    ('goland_flutter.h5', 137.7)
    """
    cfg = config if isinstance(config, Config) else load_config(config)
    check_config_size(cfg, "flutter")            # sizes bounded before any allocation
    be = make_backend(backend, jobs, scheduler, chunk_size)
    validate_flutter(cfg)                        # model.parameters as `model export` checks them
    if cfg.model.builtin == "wing" and be.kind != "loky":
        raise ConfigError("the wing flutter search runs in this process; --backend dask applies "
                          "only to the aircraft map (model.builtin: gtm_like)", key="--backend")
    h5 = Path(out_dir) / f"{cfg.name}_flutter.h5"
    check_targets([h5] + ([h5.with_suffix(".png")] if plot else []),
                  partial_dirs=[Path(f"{h5}.partial")])
    out = ensure_out_dir(out_dir)                # only once the config is known to be valid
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
        finish=lambda r: _tell(status, f"writing {h5}")
        or write_then_summary(write_flutter, r, h5, flutter_summary(r)))
    if result is None:
        return FlutterRun(result=None, summary=summary, h5_path=h5)
    pngs = []
    if plot:
        _tell(status, "plotting")
        from ..plots.common import save_figure
        from ..plots.flutter import flutter_figure
        pngs.append(save_figure(flutter_figure(result), out / f"{cfg.name}_flutter.png"))
    return FlutterRun(result=result, summary=summary, h5_path=h5, png_paths=pngs)


def flutter_summary(result) -> dict:
    """JSON-ready (encoding :mod:`ocmsweep.io.jsonenc`, schema docs/json/flutter.schema.json).

    ``null`` (optional values) where no flutter/divergence lies in the searched range.

    Parameters
    ----------
    result : AircraftFlutterResult or WingFlutterResult
        From :func:`ocmsweep.sweeps.flutter.run_flutter`.

    Returns
    -------
    dict
        Aircraft: ``name``, ``kind: "aircraft"`` and ``boundary``, one row per (mode count,
        altitude) with ``altitude_ft`` [ft], ``flutter_mach``, ``omega`` [rad/s],
        ``n_modes``.  Wing: ``name``, ``kind: "wing"``, ``flutter_speed`` [m/s],
        ``flutter_omega`` [rad/s], ``divergence_speed`` [m/s], ``density`` [kg/m^3].

    Examples
    --------
    >>> from ocmsweep.config.spec import load_config
    >>> from ocmsweep.sweeps.flutter import run_flutter
    >>> s = flutter_summary(run_flutter(load_config("configs/goland.yaml")))
    >>> s["kind"], round(s["flutter_speed"], 2), round(s["flutter_omega"], 2), s["density"]
    ('wing', 137.69, 69.41, 1.225)
    >>> round(s["divergence_speed"], 1)
    252.7
    """
    d = flutter_data(result)
    if isinstance(result, AircraftFlutterResult):
        return {"name": result.name, "kind": "aircraft",
                "boundary": summary_rows(d, ["n_modes", "altitude_ft"], AIRCRAFT_SUMMARY)}
    return {"name": result.name, "kind": "wing", **summary_values(d, WING_SUMMARY)}


def _tell(status, text):
    if status is not None:
        status(text)


def flutter_tables(s: dict) -> list:
    """Aircraft: one row per (modes, altitude); wing: one row.

    Parameters
    ----------
    s : dict
        The summary of :func:`ocmsweep.workflows.flutter.flutter_summary`.  Aircraft
        (``gtm_like``): ``name`` and ``boundary``, rows with ``n_modes``, ``altitude_ft``
        [ft], ``flutter_mach`` (``None``: no flutter in the Mach range) and ``omega``
        [rad/s].  Wing: ``name``, ``density`` [kg/m³], ``flutter_speed`` [m/s],
        ``flutter_omega`` [rad/s] and ``divergence_speed`` [m/s] (each ``None`` when not
        found in the speed range).

    Returns
    -------
    list of TableData
        One table: ``"NAME: open-loop flutter boundary"`` (aircraft) or
        ``"NAME: flutter and divergence"`` (wing).

    Examples
    --------
    A hand-made wing summary (the Goland wing's numbers, rounded; no divergence found):

    >>> s = {"name": "goland", "density": 1.225, "flutter_speed": 137.69,
    ...      "flutter_omega": 69.407, "divergence_speed": None}
    >>> table, = flutter_tables(s)
    >>> table.title
    'goland: flutter and divergence'
    >>> [c.fmt(v) for c, v in zip(table.columns, table.rows[0])]
    ['1.225', '137.69', '69.407', 'none in range']

    A hand-made aircraft summary (the first row is rounded from ``configs/gtm_flutter.yaml``,
    Fig. 11; the second has no flutter in the Mach range):

    >>> s = {"name": "gtm_flutter", "boundary": [
    ...     {"n_modes": 10, "altitude_ft": 5000.0, "flutter_mach": 0.61801, "omega": 39.1},
    ...     {"n_modes": 20, "altitude_ft": 35000.0, "flutter_mach": None, "omega": None}]}
    >>> table, = flutter_tables(s)
    >>> [c.header for c in table.columns]
    ['modes', 'altitude [ft]', 'flutter Mach', 'flutter ω [rad/s]']
    >>> for row in table.rows:
    ...     print([c.fmt(v) for c, v in zip(table.columns, row)])
    ['10', '5000', '0.61801', '39.1']
    ['20', '35000', 'none in range', '—']
    """

    none = lambda spec: (lambda v: "none in range" if v is None else num_text(v, spec))  # noqa: E731
    if "boundary" in s:
        cols = [declared_column("n_modes", str),
                declared_column("altitude_ft", lambda v: f"{v:.0f}"),
                declared_column("flutter_mach", none(".5f")),
                declared_column("flutter_omega", lambda v: num_text(v, ".4g"))]
        rows = [[r["n_modes"], r["altitude_ft"], r["flutter_mach"], r["omega"]]
                for r in s["boundary"]]
        return [TableData(f"{s['name']}: open-loop flutter boundary", cols, rows)]
    cols = [declared_column("density", lambda v: f"{v:g}"),
            declared_column("flutter_speed", none(".5g")),
            declared_column("flutter_omega", none(".5g")),
            declared_column("divergence_speed", none(".5g"))]
    rows = [[s["density"], s["flutter_speed"], s["flutter_omega"], s["divergence_speed"]]]
    return [TableData(f"{s['name']}: flutter and divergence", cols, rows)]
