"""``ocmsweep simulate`` / ``verify`` / ``transient``: the adaptive loop in the time domain.

Keyword-only entry points callable from notebooks; the CLI only parses and prints.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..defaults import API_JOBS, JOBS, OUT_DIR
from ..config.spec import Config, config_to_yaml, load_config
from ..io.hdf5 import check_targets, config_hash, ensure_out_dir
from ..core.convergence import CONVERGENCE_RTOL
from ..sweeps.simulation import (SimulationDiverged, TransientResult, VerifyResult,
                         finite_or_none, count_transient_batches, resolve_cases, run_cases,
                         run_transient, run_verify)
from ..io.declarations import (SIMULATION_SUMMARY, TRANSIENT_COLUMNS, TRANSIENT_SUMMARY,
                               simulation_data, transient_data)
from ..io.simulation import write_transient
from ..io.summary import summary_rows
from ..io.tables import Column, TableData, convergence_text, declared_column, num_text
from ..config.limits import check_config_size
from ..sweeps.budget import check_cases, check_transient, check_verify
from ..sweeps.lock import result_lock
from ..sweeps.resumable import make_backend, run_resumable, write_then_summary

__all__ = ["SimulateRun", "VerifyRun", "TransientRun", "simulate_cases", "verify",
           "transient", "verify_summary", "simulation_summary", "transient_summary",
           "simulate_tables", "transient_tables", "verify_tables"]


@dataclass(frozen=True)
class SimulateRun:
    """What :func:`simulate_cases` computed and wrote."""

    runs: list
    results: list
    summary: dict
    h5_path: Optional[Path]
    png_paths: list = field(default_factory=list)

    @property
    def unexpected_divergence(self) -> list:
        """Cases that diverged without ``allow_divergence``."""
        return [c for c in self.summary["cases"] if c["diverged"] and not c["allow_divergence"]]

    def divergence_error(self) -> Optional[SimulationDiverged]:
        """The error to report for the first unexpected divergence (``None`` if none)."""
        if not self.unexpected_divergence:
            return None
        c = self.unexpected_divergence[0]
        i = [r.name for r in self.runs].index(c["name"])
        where = f"; computed part kept in {self.h5_path}" if self.h5_path else ""
        return SimulationDiverged(
            f"case {c['name']!r} blew up at t = {c['diverged_time']:.6g} s "
            f"(state norm {c['diverged_norm']:.3g}){where}", key=f"simulation.cases.{i}")


@dataclass(frozen=True)
class VerifyRun:
    """What :func:`verify` computed and wrote (``paths``: the JSON and HDF5 files, if any)."""

    result: VerifyResult
    summary: dict
    paths: list = field(default_factory=list)


@dataclass(frozen=True)
class TransientRun:
    result: Optional[TransientResult]          # None: --resume found the file complete
    summary: dict
    h5_path: Optional[Path]
    png_paths: list = field(default_factory=list)


def _load(config):
    if isinstance(config, Config):
        return config, None
    return load_config(config), Path(config).resolve().parent


def simulate_cases(*, config, out_dir=OUT_DIR, nu: Optional[float] = None,
                   tau: Optional[float] = None, gamma_scale: Optional[float] = None,
                   plot: bool = True, write: bool = True, raise_on_divergence: bool = False,
                   progress: Optional[Callable[[int, int], None]] = None,
                   status: Optional[Callable[[str], None]] = None,
                   jobs: int = API_JOBS, check: bool = True) -> SimulateRun:
    """Run the config's ``simulation`` cases; write ``<name>_sim.h5`` and plots.

    Each case is resolved by :func:`ocmsweep.sweeps.simulation.resolve_cases` (defaults
    merged into it, then the overrides), its step count and memory are bounded by the
    config's ``limits`` before anything runs, and it is simulated by
    :func:`ocmsweep.core.simulate.simulate` (Eqs. 1-7).

    Parameters
    ----------
    config : str, Path or Config
        YAML path (relative command files resolve against its folder) or a validated config
        with a ``simulation`` section.
    out_dir : str or Path
        Output directory (created if missing, only with ``write``).
    nu, tau, gamma_scale : float, optional
        Override ν_x = ν_y, the delay τ [s] and the Γ factor of every case.
    plot, write : bool
        Write ``<name>_sim.png`` and ``<name>_<case>.png`` / the HDF5 file (no plots without
        ``write``).
    raise_on_divergence : bool
        After writing, raise :class:`~ocmsweep.sweeps.simulation.SimulationDiverged` (exit
        status 3) if a case without ``allow_divergence`` diverged.
    progress : callable, optional
        ``progress(done, total)`` in cases.
    status : callable, optional
        ``status(text)`` before writing and plotting.
    jobs : int
        Worker processes; the cases run in parallel (results identical to ``jobs=1``).
    check : bool
        Rerun each case at half its step; each case's ``convergence`` (``dt``,
        ``dt_check``, ``max_relative_change``, ``converged``) compares the two.

    Returns
    -------
    SimulateRun
        ``runs`` (resolved cases), ``results`` (one
        :class:`~ocmsweep.core.simulate.SimulationResult` per case), ``summary``
        (:func:`simulation_summary`), ``h5_path`` (``None`` without
        ``write``) and ``png_paths``.

    Raises
    ------
    ConfigError
        For invalid input (keys ``simulation.cases.<i>.*``, ``--nu``, ...), a case over the
        step/memory limits, or an existing output that may not be replaced; nothing is
        written then.
    SimulationDiverged
        With ``raise_on_divergence``, after writing (key ``simulation.cases.<i>``).

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "scalar_sim",      # Eqs. (19)-(20): x' = x - 3u, y = x
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"defaults": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
    ...                                 "t_final": 2.0},
    ...                    "cases": [{"name": "mrac", "nu": 0.0},
    ...                              {"name": "ocm", "nu": 1.0, "tau": 0.01}]}})
    >>> import tempfile
    >>> run = simulate_cases(config=cfg, out_dir=tempfile.mkdtemp(), plot=False)
    >>> run.h5_path.name
    'scalar_sim_sim.h5'
    >>> [(c["name"], c["diverged"], c["n_steps"]) for c in run.summary["cases"]]
    [('mrac', False, 200), ('ocm', False, 400)]
    >>> run.unexpected_divergence
    []
    """
    cfg, base = _load(config)
    runs = resolve_cases(cfg, nu=nu, tau=tau, gamma_scale=gamma_scale, base_dir=base)
    check_cases(runs, cfg.resources, check=check)   # steps and memory bounded before running
    if write:
        check_targets([Path(out_dir) / f"{cfg.name}_sim.h5"]
                      + ([Path(out_dir) / f"{cfg.name}_{r.name}.png" for r in runs]
                         + [Path(out_dir) / f"{cfg.name}_sim.png"] if plot else []))
    out = ensure_out_dir(out_dir) if write else None
    results = run_cases(runs, progress=progress, jobs=jobs, check=check)
    summary = simulation_summary(cfg.name, runs, results)
    h5, pngs = None, []
    if out is not None:
        from ..io.simulation import write_simulation
        _tell(status, f"writing {out / f'{cfg.name}_sim.h5'}")
        with result_lock(out / f"{cfg.name}_sim.h5"):       # one writer per result
            h5 = write_simulation(cfg.name, config_to_yaml(cfg), runs, results,
                                  out / f"{cfg.name}_sim.h5", summary=summary)
            if plot:
                _tell(status, "plotting")
                from ..plots.simulation import case_figure, cases_figure, save_figure
                pngs.append(save_figure(cases_figure(cfg.name, runs, results),
                                        out / f"{cfg.name}_sim.png"))
                for r, s in zip(runs, results):
                    pngs.append(save_figure(case_figure(r, s),
                                            out / f"{cfg.name}_{r.name}.png"))
    run = SimulateRun(runs=runs, results=results, summary=summary, h5_path=h5, png_paths=pngs)
    err = run.divergence_error()
    if raise_on_divergence and err is not None:
        raise err
    return run


def verify(*, config, jobs: int = JOBS,
           progress: Optional[Callable[[int, int], None]] = None, check: bool = True,
           out_dir=None, status: Optional[Callable[[str], None]] = None) -> VerifyRun:
    """Simulate both sides of each predicted boundary and classify (see :func:`run_verify`).

    Steps and memory of the runs are bounded by the config's ``limits`` first
    (:func:`ocmsweep.sweeps.budget.check_verify`).  With ``out_dir`` the summary is written
    to ``<name>_verify.json`` and the declared variables
    (:func:`ocmsweep.io.declarations.verify_data`) to ``<name>_verify.h5``, each atomically;
    without it nothing is written.

    Parameters
    ----------
    config : str, Path or Config
        YAML path or a validated config with a ``verify`` section.
    jobs : int
        Worker processes for the delay points (>= 1).
    progress : callable, optional
        ``progress(done, total)`` in predicted boundaries.
    check : bool
        Run each comparison also at half its step (``--no-check``: not); each case's
        ``convergence`` compares the two.
    out_dir : str or Path, optional
        Output directory (created if missing).
    status : callable, optional
        ``status(text)`` before writing.

    Returns
    -------
    VerifyRun
        ``result`` (:class:`~ocmsweep.sweeps.simulation.VerifyResult`), ``summary``
        (:func:`verify_summary`) and ``paths`` (the files written).

    Raises
    ------
    ConfigError
        ``verify`` when the section is missing, ``--jobs`` < 1, runs over the limits, or
        invalid run settings (keys below ``verify.run``); an output that may not be replaced.

    Examples
    --------
    The scalar system's delay margin at ν = 1 (t_d = 0.141325 s, ``configs/scalar_sim.yaml``)
    simulated at 0.8 and 1.25 t_d:

    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "scalar_verify",
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "verify": {"run": {"gamma_x": 1.0e6, "gamma_y": 1.0e6, "x0": [1.0], "t_final": 2.0},
    ...                "tau_at_nu": [1.0], "factors": [0.8, 1.25], "search": {"enabled": False}}})
    >>> run = verify(config=cfg, jobs=1)
    >>> [(c["factor"], c["predicted_stable"], c["measured_stable"], c["verdict"])
    ...  for c in run.summary["cases"]]
    [(0.8, True, True, 'agrees'), (1.25, False, False, 'agrees')]
    """
    cfg, base = _load(config)
    check_verify(cfg, base_dir=base, check=check)  # steps and memory bounded before running
    targets = ([] if out_dir is None else
               [Path(out_dir) / f"{cfg.name}_verify.json", Path(out_dir) / f"{cfg.name}_verify.h5"])
    check_targets(targets)
    res = run_verify(cfg, base_dir=base, jobs=jobs, progress=progress, check=check)
    summary = verify_summary(res)
    paths = []
    if out_dir is not None:
        from ..io.jsonenc import write_summary_json
        from ..io.simulation import write_verify
        paths.append(write_summary_json(summary, out_dir, "verify", status=status))
        _tell(status, f"writing {targets[1]}")
        with result_lock(targets[1]):                   # one writer per result
            paths.append(write_verify(res, targets[1], summary=summary))
    return VerifyRun(result=res, summary=summary, paths=paths)


def verify_summary(res: VerifyResult) -> dict:
    """JSON-ready: ``{"name", "cases": [...], "boundaries": [...], "skipped": [...]}``.

    Parameters
    ----------
    res : VerifyResult
        From :func:`ocmsweep.sweeps.simulation.run_verify`.

    Returns
    -------
    dict
        ``name``; ``cases``, ``boundaries``, ``skipped`` as the ``to_dict()`` forms of
        :class:`~ocmsweep.sweeps.simulation.VerifyCase` (each with its ``dt`` and
        ``convergence``), :class:`~ocmsweep.sweeps.simulation.VerifyBoundary` and
        :class:`~ocmsweep.sweeps.simulation.VerifySkip`; ``n_failed`` (cases predicted
        stable that were not); ``convergence`` (``max_relative_change`` over the cases and
        boundaries, ``n_not_converged``, ``converged``) or ``None`` when none was checked.

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "scalar_verify",
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "verify": {"run": {"gamma_x": 1.0e6, "gamma_y": 1.0e6, "x0": [1.0], "t_final": 2.0},
    ...                "tau_at_nu": [1.0], "factors": [0.8, 1.25], "search": {"enabled": False}}})
    >>> from ocmsweep.sweeps.simulation import run_verify
    >>> s = verify_summary(run_verify(cfg, jobs=1))
    >>> sorted(s), s["n_failed"]
    (['boundaries', 'cases', 'convergence', 'n_failed', 'name', 'skipped'], 0)
    >>> c = s["cases"][1]
    >>> c["parameter"], round(c["value"], 5), round(c["omega_predicted"], 3), c["verdict"]
    ('tau', 0.17666, 10.439, 'agrees')
    >>> c["convergence"]["dt_check"] == 2 * c["dt"], s["convergence"]["n_not_converged"]
    (True, 0)
    """
    checked = [c.convergence for c in res.cases + res.boundaries if c.convergence is not None]
    worst = max((cv.max_relative_change for cv in checked), default=0.0)
    return {"name": res.name, "cases": [c.to_dict() for c in res.cases],
            "boundaries": [b.to_dict() for b in res.boundaries],
            "skipped": [k.to_dict() for k in res.skipped], "n_failed": res.n_failed,
            "convergence": None if not checked else {
                "max_relative_change": finite_or_none(worst),
                "n_not_converged": res.n_not_converged,
                "converged": res.n_not_converged == 0}}


def transient(*, config, out_dir=OUT_DIR, jobs: int = JOBS, plot: bool = True,
              write: bool = True, backend: str = "loky", scheduler: Optional[str] = None,
              chunk_size: Optional[int] = None, resume: bool = False,
              progress: Optional[Callable[[int, int], None]] = None,
              status: Optional[Callable[[str], None]] = None,
              check: bool = True) -> TransientRun:
    """Transient metrics over the config's (τ, Γ scale, ν) grid; ``<name>_transient.h5``/``.png``.

    ``backend``, ``scheduler``, ``chunk_size`` (simulation batches per saved chunk, default 1)
    and ``resume`` as for :func:`ocmsweep.workflows.region.region`.  The grid size, steps
    and memory are bounded by the config's ``limits`` first; the computation is
    :func:`ocmsweep.sweeps.simulation.run_transient`.

    Parameters
    ----------
    config : str, Path or Config
        YAML path or a validated config with a ``transient`` section.
    out_dir : str or Path
        Output directory (created if missing, only with ``write``).
    jobs : int
        Local worker processes (loky backend, >= 1).
    plot : bool
        Also write ``<name>_transient.png``.
    write : bool
        Write the HDF5 file (and plot); without it nothing is written, nothing is saved for
        ``resume`` and ``chunk_size``/``resume`` are not used.
    backend : {"loky", "dask"}
        Local processes or a dask.distributed cluster.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of the dask scheduler (with ``backend="dask"``).
    chunk_size : int, optional
        Simulation batches per saved chunk (default 1).
    resume : bool
        Continue from ``<name>_transient.h5.partial/``; a complete file for this config is
        not recomputed (then ``result`` is ``None``).
    progress : callable, optional
        ``progress(done, total)`` in batches.
    status : callable, optional
        ``status(text)`` before writing and plotting.
    check : bool
        Rerun every batch at half its step (``step_change`` per point, ``convergence``).

    Returns
    -------
    TransientRun
        ``result`` (:class:`~ocmsweep.sweeps.simulation.TransientResult` or ``None``),
        ``summary`` (:func:`transient_summary`), ``h5_path`` (``None`` without ``write``)
        and ``png_paths``.

    Raises
    ------
    ConfigError
        For invalid input or a grid over the limits; nothing is written then.
    Interrupted
        On Ctrl-C (saved chunks kept for ``resume``).

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "toy_transient",
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "transient": {"run": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0], "t_final": 5.0},
    ...                   "nu": [0.0, 1.0], "gamma_scale": [1.0], "tau": [0.0, 0.1]}})
    >>> import tempfile
    >>> out = tempfile.mkdtemp()
    >>> run = transient(config=cfg, out_dir=out, jobs=1, plot=False)
    >>> run.h5_path.name, run.result.n_batches
    ('toy_transient_transient.h5', 2)
    >>> again = transient(config=cfg, out_dir=out, jobs=1, plot=False, resume=True)
    >>> again.result is None, again.summary == run.summary     # complete: not recomputed
    (True, True)
    """
    cfg, base = _load(config)
    check_config_size(cfg, "transient")          # grid, then steps and memory, bounded first
    check_transient(cfg, base_dir=base, check=check)
    be = make_backend(backend, jobs, scheduler, chunk_size)
    if not write:
        res = run_transient(cfg, base_dir=base, backend=be, progress=progress, check=check)
        return TransientRun(result=res, summary=transient_summary(res), h5_path=None, png_paths=[])
    n_batches = count_transient_batches(cfg, base_dir=base)
    h5 = Path(out_dir) / f"{cfg.name}_transient.h5"
    check_targets([h5] + ([h5.with_suffix(".png")] if plot else []),
                  partial_dirs=[Path(f"{h5}.partial")])
    out = ensure_out_dir(out_dir)                # only once the config is known to be valid
    res, summary = run_resumable(
        h5=h5, digest=config_hash(config_to_yaml(cfg)),
        n_items=n_batches, backend=be,
        chunk_size=chunk_size or 1, resume=resume, command="transient",
        compute=lambda done, save, size: run_transient(cfg, base_dir=base, backend=be,
                                                       chunk_size=size, completed=done,
                                                       on_chunk=save, progress=progress,
                                                       check=check),
        finish=lambda r: _tell(status, f"writing {h5}")
        or write_then_summary(write_transient, r, h5, transient_summary(r)))
    if res is None:
        return TransientRun(result=None, summary=summary, h5_path=h5, png_paths=[])
    pngs = []
    if plot:
        _tell(status, "plotting")
        from ..plots.simulation import save_figure, transient_figure
        pngs.append(save_figure(transient_figure(res), out / f"{cfg.name}_transient.png"))
    return TransientRun(result=res, summary=summary, h5_path=h5, png_paths=pngs)


def simulation_summary(name: str, runs, results) -> dict:
    """JSON-ready: per case the variables of the simulation table
    (:func:`~ocmsweep.io.declarations.simulation_data`, ``null`` where not finite).

    Parameters
    ----------
    name : str
        The config name.
    runs : list of ResolvedRun
        The cases as resolved (names and parameters).
    results : list of SimulationResult
        Their single-member simulations (from
        :func:`~ocmsweep.sweeps.simulation.run_cases`), same order.

    Returns
    -------
    dict
        ``name`` and ``cases``, each with ``name``, ``growth_rate`` [1/s],
        ``max_abs_output``, ``final_gain_norm``, ``diverged``, ``diverged_time`` [s],
        ``diverged_norm``, ``frozen_abscissa`` [1/s], ``nu_x``, ``nu_y``, ``tau`` [s],
        ``gamma_scale``, ``rho`` (``null``: no LTR), ``gamma_x_norm``, ``gamma_y_norm``,
        ``t_final`` [s], ``t_end`` [s] (last sample), ``dt`` [s], ``n_steps``,
        ``allow_divergence`` and ``convergence`` (``dt``, ``dt_check``,
        ``max_relative_change``, ``converged``; ``null`` when not checked).

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.simulation import resolve_cases, run_cases

    The scalar system of Eqs. (19)-(20) (x' = x - 3u, y = x), MRAC for 2 s:

    >>> case = {"name": "mrac", "nu": 0.0, "gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
    ...         "t_final": 2.0}
    >>> runs = resolve_cases(parse_config({"name": "scalar", "simulation": {"cases": [case]},
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]}}))
    >>> s = simulation_summary("scalar", runs, run_cases(runs))["cases"][0]
    >>> s["name"], s["diverged"], s["diverged_time"], s["dt"], s["n_steps"]
    ('mrac', False, None, 0.01, 200)
    >>> s["convergence"]["dt_check"], s["convergence"]["converged"]   # against twice the step
    (0.02, True)
    >>> round(s["frozen_abscissa"], 6)          # -sqrt(2) = A_c - L C_c (plant = model)
    -1.414214
    """
    cases = []
    for c in summary_rows(simulation_data(name, "", runs, results), ["case"],
                          SIMULATION_SUMMARY):
        cv = {k: c.pop(k) for k in ("dt_check", "max_relative_change", "converged")}
        c["convergence"] = None if cv["converged"] is None else {"dt": c["dt"], **cv}
        cases.append(c)
    return {"name": name, "cases": cases}


def transient_summary(res: TransientResult) -> dict:
    """JSON-ready: axes and, per grid point, the metrics (``null`` for NaN/inf).

    Parameters
    ----------
    res : TransientResult
        From :func:`ocmsweep.sweeps.simulation.run_transient`.

    Returns
    -------
    dict
        ``name``, ``axes`` (``tau`` [s], ``gamma_scale``, ``nu`` lists),
        ``settling_fraction``, ``activity_frequency_hz`` and ``points``: one dict per grid
        point in (tau, gamma_scale, nu) C order with the axis values, every metric of
        :data:`~ocmsweep.sweeps.simulation.TRANSIENT_METRICS` (``diverged`` as a bool) and
        ``converged`` (its ``step_change`` ≤ 1 %; ``None`` unchecked); ``convergence``
        (``max_relative_change``, ``n_not_converged``, ``converged``) or ``None`` without
        the half-step check.

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "toy_transient",
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "transient": {"run": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0], "t_final": 5.0},
    ...                   "nu": [0.0, 1.0], "gamma_scale": [1.0], "tau": [0.0, 0.1]}})
    >>> from ocmsweep.sweeps.simulation import run_transient
    >>> s = transient_summary(run_transient(cfg, jobs=1))
    >>> s["axes"]
    {'tau': [0.0, 0.1], 'gamma_scale': [1.0], 'nu': [0.0, 1.0]}
    >>> p = s["points"][0]
    >>> p["tau"], p["nu"], round(p["settling_time"], 4), p["diverged"]
    (0.0, 0.0, 2.9093, False)
    """
    points = summary_rows(transient_data(res), ["tau", "gamma_scale", "nu"], TRANSIENT_SUMMARY)
    ch = res.metrics["step_change"]
    checked = bool(np.all(np.isfinite(ch) | np.isinf(ch)))
    worst = float(np.max(ch)) if checked and ch.size else None
    return {"name": res.name, "axes": {"tau": res.tau.tolist(),
                                       "gamma_scale": res.gamma_scale.tolist(),
                                       "nu": res.nu.tolist()},
            "settling_fraction": res.settling_fraction,
            "activity_frequency_hz": res.activity_frequency, "points": points,
            "convergence": None if not checked else {
                "max_relative_change": finite_or_none(worst),
                "n_not_converged": int(np.sum(ch > CONVERGENCE_RTOL)),
                "converged": bool(worst <= CONVERGENCE_RTOL)}}


def _tell(status, text):
    if status is not None:
        status(text)


def simulate_tables(s: dict) -> list:
    """One row per case.

    Columns: case name, ν_x, ν_y, τ [s], Γ scale, ‖Γ_x‖ (0: the baseline LQG), ρ (LTR),
    run length [s], growth rate [1/s], max |y|, final ‖K‖, the frozen loop's spectral
    abscissa α [1/s], and when the run diverged [s] (``no``).

    Parameters
    ----------
    s : dict
        The summary of :func:`ocmsweep.workflows.simulate.simulate_cases` (``run.summary``):
        ``name`` and ``cases``, each with ``name``, ``nu_x``, ``nu_y``, ``tau``,
        ``gamma_scale``, ``gamma_x_norm``, ``rho``, ``t_final``, ``growth_rate``,
        ``max_abs_output``, ``final_gain_norm``, ``frozen_abscissa``, ``diverged`` and
        ``diverged_time``.

    Returns
    -------
    list of TableData
        One table, titled ``"NAME: adaptive-loop simulations"``.

    Examples
    --------
    The scalar system of Eqs. (19)-(20), Γ = 100, 2 s (nothing written):

    >>> from ocmsweep import parse_config
    >>> from ocmsweep.workflows.simulate import simulate_cases
    >>> cfg = parse_config({"name": "tiny", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"defaults": {"gamma_x": 100.0, "gamma_y": 100.0, "x0": [1.0],
    ...                                 "t_final": 2.0},
    ...                    "cases": [{"name": "ocm", "nu": 1.0, "tau": 0.01}]}})
    >>> run = simulate_cases(config=cfg, write=False, plot=False)
    >>> table, = simulate_tables(run.summary)
    >>> table.title
    'tiny: adaptive-loop simulations'
    >>> [c.header for c in table.columns][:5], [c.header for c in table.columns][8:]
    (['case', 'ν_x', 'ν_y', 'τ [s]', 'Γ scale'], ['growth [1/s]', 'max |y|', '‖K‖ final', 'frozen α [1/s]', 'diverged at [s]', 'dt [s]', 'converged'])
    >>> [c.fmt(v) for c, v in zip(table.columns, table.rows[0])]
    ['ocm', '1', '1', '0.01', '1', '100', 'none', '2', '-1.418', '1.052', '0.8649', '-1.414', 'no', '0.005', 'yes, 0.015 % against 2 dt']
    """

    g = lambda v: num_text(v, ".4g")  # noqa: E731
    d = declared_column
    cols = [d("case", str), d("nu_x", lambda v: f"{v:g}"),
            d("nu_y", lambda v: f"{v:g}"), d("tau", lambda v: f"{v:g}"),
            d("gamma_scale", lambda v: f"{v:g}"),
            d("gamma_x_norm", lambda v: "0 (baseline)" if v == 0 else f"{v:.3g}"),
            d("rho", lambda v: "none" if v is None else f"{v:g}"),
            d("t_final", lambda v: f"{v:g}"),
            d("growth_rate", g), d("max_abs_output", g),
            d("final_gain_norm", g), d("frozen_abscissa", g),
            d("diverged_time", lambda v: "no" if v is None else f"{v:.4g}"),
            d("dt", lambda v: f"{v:.4g}"),
            d("converged", convergence_text)]
    rows = [[c["name"], c["nu_x"], c["nu_y"], c["tau"], c["gamma_scale"], c.get("gamma_x_norm"),
             c.get("rho"), c["t_final"],
             c["growth_rate"], c["max_abs_output"], c["final_gain_norm"], c["frozen_abscissa"],
             c["diverged_time"] if c["diverged"] else None, c["dt"], c.get("convergence")]
            for c in s["cases"]]
    return [TableData(f"{s['name']}: adaptive-loop simulations", cols, rows)]


def transient_tables(s: dict):
    """One row per (τ, Γ scale, ν) point; counts of diverged/unstable points as a note.

    Columns: τ [s], Γ scale, ν, then one per metric of the points (peak |u|, peak |y|,
    settling time [s], control activity, final ‖K‖, growth rate [1/s], diverged).

    Parameters
    ----------
    s : dict
        The summary of :func:`ocmsweep.workflows.simulate.transient_summary`: ``name``,
        ``axes`` (``tau``, ``gamma_scale``, ``nu``) and ``points``, each with ``tau``,
        ``gamma_scale``, ``nu`` and the metrics (``None``: not finite / not reached).

    Returns
    -------
    tables : list of TableData
        One table, titled ``"NAME: transient metrics"``.
    notes : list of str
        One line: the grid size and how many points diverged or are unstable (growth
        rate >= 0 or none).

    Examples
    --------
    The scalar system with Γ = 100 for 2 s at ν = 0 and ν = 1 (nothing written):

    >>> from ocmsweep import parse_config
    >>> from ocmsweep.workflows.simulate import transient
    >>> cfg = parse_config({"name": "tiny", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "transient": {"run": {"gamma_x": 100.0, "gamma_y": 100.0, "x0": [1.0],
    ...                           "t_final": 2.0},
    ...                   "nu": [0.0, 1.0], "gamma_scale": [1.0], "tau": [0.0]}})
    >>> (table,), notes = transient_tables(transient(config=cfg, write=False, jobs=1).summary)
    >>> [c.header for c in table.columns]
    ['τ [s]', 'Γ scale', 'ν', 'peak |u|', 'peak |y|', 'settling [s]', 'activity', '‖K‖ final', 'growth [1/s]', 'diverged', 'change vs 2 dt', 'converged']
    >>> for row in table.rows:
    ...     print([c.fmt(v) for c, v in zip(table.columns, row)][:10])
    ['0', '1', '0', '0.9517', '1.035', '—', '0.004377', '0.7838', '-1.38', 'no']
    ['0', '1', '1', '0.6643', '1.043', '—', '0.004967', '0.8642', '-1.42', 'no']
    >>> [row[-1] for row in table.rows]                    # within 1 % at half the step
    [True, True]
    >>> notes[0]
    '1 τ × 1 Γ scale × 2 ν = 2 points; diverged: 0; unstable (growth ≥ 0 or diverged): 0'

    """
    pts = s["points"]
    axis = lambda v: f"{v:g}"  # noqa: E731
    cols = [declared_column(k, axis if k in ("tau", "gamma_scale", "nu")
                            else lambda v: num_text(v, ".4g")) for k in TRANSIENT_COLUMNS]
    rows = [[p[k] for k in TRANSIENT_COLUMNS] for p in pts]
    ax = s["axes"]
    n_div = sum(1 for p in pts if p.get("diverged"))
    n_uns = sum(1 for p in pts if p.get("growth_rate") is None or p["growth_rate"] >= 0)
    notes = [f"{len(ax['tau'])} τ × {len(ax['gamma_scale'])} Γ scale × {len(ax['nu'])} ν = "
             f"{len(pts)} points; diverged: {n_div}; unstable (growth ≥ 0 or diverged): {n_uns}"]
    notes.append(_convergence_note(s.get("convergence"), "batch", "point"))
    return [TableData(f"{s['name']}: transient metrics", cols, rows)], notes


def verify_tables(s: dict):
    """The comparisons, and where the simulation becomes unstable.

    First table, one row per simulated comparison: parameter (``nu`` or ``tau``), ν, the
    predicted boundary, the simulated value, the amplitude (multiple of ``x0``), run
    length [s], the predicted and the frozen-loop stability, the measured growth rate
    [1/s], the verdict, the step [s] and whether the comparison is converged (its run at
    twice the step changes it by at most 1 %; ``NOT CONVERGED`` otherwise).  Second table
    (only when the search ran): per boundary the last stable and first unstable simulated
    value, their ratios to the prediction and whether the bracket holds at half the step.
    Headers and CSV names are those of the declared variables
    (:func:`ocmsweep.io.declarations.verify_data`).

    Parameters
    ----------
    s : dict
        The summary of :func:`ocmsweep.workflows.simulate.verify_summary`: ``name``,
        ``cases``, ``boundaries``, ``skipped`` (each entry of ``skipped`` with ``nu``
        and ``reason``) and ``convergence``.

    Returns
    -------
    tables : list of TableData
        ``"NAME: simulation vs asymptotic prediction"`` and, if there are boundaries,
        ``"where the simulation becomes unstable"``.
    notes : list of str
        ``"skipped tau at nu = V: REASON"`` per skipped delay check, and the convergence
        line (how many comparisons are not converged, or "not checked").

    Examples
    --------
    The scalar system's delay margin at ν = 1, simulated with Γ = 1e4 for 2 s:

    >>> from ocmsweep import parse_config
    >>> from ocmsweep.workflows.simulate import verify
    >>> cfg = parse_config({"name": "tiny", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "verify": {"run": {"gamma_x": 1.0e4, "gamma_y": 1.0e4, "x0": [1.0], "t_final": 2.0},
    ...                "tau_at_nu": [1.0], "search": {"enabled": False}}})
    >>> tables, notes = verify_tables(verify(config=cfg, jobs=1).summary)
    >>> [t.title for t in tables], notes[-1]
    (['tiny: simulation vs asymptotic prediction'], 'convergence (each comparison also run at twice its step): largest change 1.3 %; 1 comparison(s) NOT CONVERGED (> 1 %)')
    >>> for row in tables[0].rows:
    ...     print([c.fmt(v) for c, v in zip(tables[0].columns, row)][:10])
    ['tau', '1', '0.141325', '0.11306', '1', '2', 'stable', '-1.374', 'stable', 'agrees']
    ['tau', '1', '0.141325', '0.176656', '1', '2', 'unstable', '0.7775', 'stable', 'agrees']
    >>> [row[-1]["converged"] for row in tables[0].rows]   # 1.25 t_d: ‖K‖ at 2 s moves 1.3 %
    [True, False]
    """
    from ..io.declarations import VERIFY_BOUNDARY_COLUMNS, VERIFY_COLUMNS

    st = lambda v: "—" if v is None else ("stable" if v else "unstable")  # noqa: E731
    g = lambda v: num_text(v, ".4g")  # noqa: E731
    fmts = {"parameter": str, "nu": lambda v: f"{v:g}", "amplitude": lambda v: f"{v:g}",
            "t_final": lambda v: f"{v:g}", "predicted_stable": st, "growth_rate": g,
            "frozen_stable": st, "verdict": str, "dt": lambda v: num_text(v, ".4g")}
    cols = [declared_column(k, fmts.get(k)) for k in VERIFY_COLUMNS]
    cols.append(Column("converged", "convergence", convergence_text))
    rows = [[c.get(k) for k in VERIFY_COLUMNS] + [c.get("convergence")] for c in s["cases"]]
    tables = [TableData(f"{s['name']}: simulation vs asymptotic prediction", cols, rows)]
    if s["boundaries"]:
        keys = {"boundary_parameter": "parameter", "boundary_nu": "nu",
                "boundary_amplitude": "amplitude"}
        not_found = lambda f: lambda v: "not found" if v is None else f(v)  # noqa: E731
        bfmts = {"boundary_parameter": str,
                 "boundary_nu": lambda v: "—" if v is None else f"{v:g}",
                 "boundary_amplitude": lambda v: f"{v:g}",
                 "simulated_first_unstable": not_found(num_text),
                 "ratio_lower": g, "ratio_upper": not_found(g)}
        bcols = [declared_column(k, bfmts.get(k)) for k in VERIFY_BOUNDARY_COLUMNS]
        bcols.append(Column("converged", "convergence", convergence_text))
        brows = [[b.get(keys.get(k, k)) for k in VERIFY_BOUNDARY_COLUMNS]
                 + [b.get("convergence")] for b in s["boundaries"]]
        tables.append(TableData("where the simulation becomes unstable", bcols, brows))
    notes = [f"skipped tau at nu = {sk['nu']:g}: {sk['reason']}" for sk in s["skipped"]]
    notes.append(_convergence_note(s.get("convergence"), "comparison", "comparison"))
    return tables, notes


def _convergence_note(cv, each: str, items: str) -> str:
    """The table note of a summary's ``convergence`` block (``None``: not checked)."""
    if cv is None:
        return "convergence: not checked (--no-check)"
    worst = cv["max_relative_change"]
    return (f"convergence (each {each} also run at twice its step): largest change "
            f"{'a verdict flip' if worst is None else f'{100 * worst:.2g} %'}; "
            f"{cv['n_not_converged']} {items}(s) NOT CONVERGED (> 1 %)")



