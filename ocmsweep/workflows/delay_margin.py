"""``ocmsweep delay-margin``: time-delay margins of A_cl∞ versus ν (Section III.A.1)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

from ..defaults import JOBS, OUT_DIR
from ..config.spec import Config, config_to_yaml, load_config, resolve_axes
from ..config.limits import check_config_size
from ..sweeps.delay import DelayResult, run_delay
from ..io.declarations import DELAY_SUMMARY, delay_data
from ..io.summary import summary_rows
from ..io.tables import Column, TableData, declared_column, num_text, scenario_columns
from ..io.hdf5 import check_targets, config_hash, ensure_out_dir, write_delay
from ..sweeps.region import scenario_grid
from ..sweeps.resumable import make_backend, run_resumable, write_then_summary

__all__ = ["DelayRun", "delay_margin", "delay_summary", "delay_tables"]


@dataclass(frozen=True)
class DelayRun:
    """What :func:`delay_margin` computed and wrote (``result`` None: resumed, complete)."""

    result: Optional[DelayResult]
    summary: dict
    h5_path: Optional[Path]
    png_paths: list = field(default_factory=list)


def delay_margin(*, config, nu: Optional[list] = None, out_dir=OUT_DIR, jobs: int = JOBS,
                 plot: bool = True, write: bool = True, method: Optional[str] = None,
                 backend: str = "loky", scheduler: Optional[str] = None,
                 chunk_size: Optional[int] = None, resume: bool = False,
                 progress: Optional[Callable[[int, int], None]] = None,
                 status: Optional[Callable[[str], None]] = None) -> DelayRun:
    """Delay margins t_d [s] and crossing frequencies ω [rad/s] over ν.

    Parameters
    ----------
    config : str, Path or Config
    nu : list of float, optional
        Evaluate only these diagonal points (``--nu``); they are written (with ``write``) to
        ``<name>_delay_nu.h5``, so the full sweep's ``<name>_delay.h5`` is never replaced.
    out_dir : str or Path
        Output directory for ``<name>_delay.h5`` and ``<name>_delay.png``.
    jobs : int
        Local worker processes for the scenarios.
    plot, write : bool
        Write the plot / the HDF5 file.
    method : str, optional
        Overrides ``delay.method`` (``--method``).
    backend, scheduler, chunk_size, resume, progress, status
        As :func:`ocmsweep.workflows.region.region`.
    """
    cfg = config if isinstance(config, Config) else load_config(config)
    check_config_size(cfg, "delay-margin")       # sizes bounded before any allocation
    be = make_backend(backend, jobs, scheduler, chunk_size)
    if nu is not None or not write:
        result = run_delay(cfg, nu=nu, backend=be, method=method, progress=progress)
        summary, h5 = delay_summary(result), None
        if write:
            h5 = ensure_out_dir(out_dir) / f"{cfg.name}_delay_nu.h5"
            _tell(status, f"writing {h5}")
            write_delay(result, h5, summary=summary)
        return DelayRun(result=result, summary=summary, h5_path=h5)
    n = len(scenario_grid(resolve_axes(cfg)[0]))
    cfg_m = cfg.model_copy(deep=True)
    if method is not None:
        cfg_m.delay.method = method            # part of the resolved config (and its hash)
    h5 = Path(out_dir) / f"{cfg.name}_delay.h5"
    check_targets([h5] + ([h5.with_suffix(".png")] if plot else []),
                  partial_dirs=[Path(f"{h5}.partial")])
    out = ensure_out_dir(out_dir)              # only once the config is known to be valid
    result, summary = run_resumable(
        h5=h5, digest=config_hash(config_to_yaml(cfg_m)), n_items=n, backend=be,
        chunk_size=chunk_size, resume=resume, command="delay-margin",
        compute=lambda done, save, size: run_delay(cfg_m, backend=be, method=method,
                                                   chunk_size=size, completed=done,
                                                   on_chunk=save, progress=progress),
        finish=lambda r: _tell(status, f"writing {h5}")
        or write_then_summary(write_delay, r, h5, delay_summary(r)))
    if result is None:
        return DelayRun(result=None, summary=summary, h5_path=h5)
    pngs = []
    if plot and len(result.nu_axes) == 1:
        _tell(status, "plotting")
        from ..plots.common import save_figure
        from ..plots.delay import delay_figure
        pngs.append(save_figure(delay_figure(result, tau_bounds=cfg.delay.tau_bounds),
                                out / f"{cfg.name}_delay.png"))
    return DelayRun(result=result, summary=summary, h5_path=h5, png_paths=pngs)


def delay_summary(result: DelayResult) -> dict:
    """JSON-ready (encoding :mod:`ocmsweep.io.jsonenc`, schema docs/json/delay-margin.schema.json).

    One entry per (scenario, ν point).  ``nu_y`` ``null`` is +inf (no adaptation on y);
    ``delay_margin`` is 0 when unstable without delay and ``null`` (+inf) when stable for every
    delay (``status`` says which); ``omega`` is ``null`` where no crossing exists.

    Parameters
    ----------
    result : DelayResult
        A delay-margin sweep (:func:`ocmsweep.sweeps.delay.run_delay`).

    Returns
    -------
    dict
        ``name``, ``delay_at`` (``both`` or ``plant``), ``axes`` (extra axis names),
        ``method`` (methods used, comma-separated) and ``points``: per scenario and ν point
        ``nu_x``, ``nu_y``, ``params``, ``delay_margin`` [s], ``omega`` [rad/s], ``status``.

    Examples
    --------
    >>> from ocmsweep.config.spec import load_config
    >>> from ocmsweep.sweeps.delay import run_delay
    >>> cfg = load_config("configs/two_state.yaml")
    >>> summary = delay_summary(run_delay(cfg, nu=[0.1], jobs=1))
    >>> summary["delay_at"], summary["method"]
    ('both', 'pencil')
    >>> pt = summary["points"][0]
    >>> pt["nu_x"], round(pt["delay_margin"], 6), round(pt["omega"], 3), pt["status"]
    (0.1, 0.043655, 34.183, 'finite')
    """
    extra = [a.name for a in result.extra_axes]
    nu_dims = ["nu_x", "nu_y"] if len(result.nu_axes) == 2 else [result.nu_axes[0].name]
    points = summary_rows(delay_data(result), extra + nu_dims, DELAY_SUMMARY, params=extra)
    return {"name": result.name, "delay_at": result.at, "axes": extra,
            "method": ",".join(sorted({sc.method for sc in result.scenarios})), "points": points}


def _tell(status, text):
    if status is not None:
        status(text)


def delay_tables(s: dict, limit: Optional[int] = None):
    """The delay summary as one table (every point, or about ``limit`` evenly spaced).

    Columns: one per extra sweep axis, then ν_x, ν_y (∞ for a missing value), the delay
    margin t_d [s] (∞: stable for every delay), the crossing frequency ω [rad/s] and the
    status (``finite``, ``unstable at τ = 0``, ``stable for every τ``).

    Parameters
    ----------
    s : dict
        The summary of :func:`ocmsweep.workflows.delay_margin.delay_summary`: ``name``,
        ``delay_at``, ``method`` and ``points``, each with ``params``, ``nu_x``, ``nu_y``,
        ``delay_margin`` [s] (``None``: ∞), ``omega`` [rad/s] and ``status``.
    limit : int, optional
        Show every ``ceil(len(points) / limit)``-th point when there are more than
        ``limit`` points (so at most ``limit`` rows); default ``None``: all.

    Returns
    -------
    tables : list of TableData
        One table, titled ``"NAME: delay margins at DELAY_AT (METHOD)"``.
    notes : list of str
        ``"(K of N points shown; ...)"`` when points were left out, else empty.

    Examples
    --------
    The scalar system of Eqs. (19)-(27) (docs/delay_margins.md: t_d = 0.141325 s at
    ν_x = ν_y = 1):

    >>> import tempfile
    >>> from ocmsweep.workflows.delay_margin import delay_margin
    >>> run = delay_margin(config="configs/scalar.yaml", nu=[0.5, 1.0, 2.0],
    ...                    out_dir=tempfile.mkdtemp(), jobs=1)
    >>> (table,), notes = delay_tables(run.summary)
    >>> table.title, notes
    ('scalar: delay margins at both (pencil)', [])
    >>> for row in table.rows:
    ...     print([c.fmt(v) for c, v in zip(table.columns, row)])
    ['0.5', '0.5', '0.0900555', '16.7816', 'finite']
    ['1', '1', '0.141325', '10.439', 'finite']
    ['2', '2', '0.197609', '7.25597', 'finite']
    """

    pts = s["points"]
    shown = pts if limit is None or len(pts) <= limit else pts[:: -(-len(pts) // limit)]
    scols, scells = scenario_columns([p["params"] for p in shown])
    td = {"unstable_at_zero": "unstable at τ = 0", "delay_independent": "stable for every τ"}
    nu = lambda v: num_text(v, ".4g") if v is not None else "∞"  # noqa: E731
    cols = scols + [declared_column("nu_x", nu), declared_column("nu_y", nu),
                    declared_column("delay_margin", lambda v: "∞" if v is None else num_text(v)),
                    declared_column("omega"), declared_column("status", lambda v: td.get(v, v))]
    rows = [cells + [p["nu_x"], p["nu_y"], p["delay_margin"], p["omega"],
                     p["status"]]
            for cells, p in zip(scells, shown)]
    notes = []
    if len(shown) < len(pts):
        notes.append(f"({len(shown)} of {len(pts)} points shown; --format csv or json and the "
                     "HDF5 file hold all)")
    return [TableData(f"{s['name']}: delay margins at {s['delay_at']} ({s['method']})", cols,
                      rows)], notes
