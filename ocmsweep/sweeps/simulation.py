"""Orchestration of the time-domain commands: simulation cases, prediction checks, transient maps.

* :func:`resolve_run` turns a merged :class:`~ocmsweep.config.simulation.RunSpec` (plus the config's
  ``model``/``plant``/``design``) into a :class:`ResolvedRun`: the design, the true plant and
  the keyword arguments of :func:`ocmsweep.core.simulate.simulate`, with every value checked and
  every error keyed by its config path.
* :func:`run_cases` runs the ``simulation`` cases (``ocmsweep simulate``).
* :func:`run_verify` simulates on both sides of each predicted boundary — critical ν of the
  exact asymptotic intervals (:func:`ocmsweep.core.stability.stable_s_intervals`) and the delay
  margin t_d (:func:`ocmsweep.core.delay.delay_margin_ocm`) — and classifies each comparison
  (``ocmsweep verify``).
* :func:`run_transient` maps transient metrics over (τ, Γ scale, ν) grids; grid points are
  integrated together in batches (one :func:`simulate` call per batch) and batches run in
  parallel through :func:`ocmsweep.sweeps.engine.run_chunks` (``ocmsweep transient``).

Workers receive explicit task objects (:class:`PointTask`, :class:`TransientTask`) and are
module-level pure functions, as the sweep engine requires.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..config.spec import Config, config_to_yaml
from ..core.convergence import CONVERGENCE_RTOL, Convergence, compare_metrics
from ..core.delay import delay_margin, delay_margin_ocm
from ..errors import ConfigError, DesignError, OcmSweepError
from ..models.linear_model import LinearModel, perturb
from ..models.reader import read_text
from ..config.limits import MAX_COMMAND_FILE_BYTES
from ..core.ocm import OcmDesign, asymptotic_closed_loop, design_ocm, s_from_nu
from ..config.simulation import RangeAxisSpec, TransientSpec, VerifySpec, merge_runs
from ..defaults import API_JOBS, JOBS, RUN
from ..core.simulate import (Command, InputLimits, RelativeChain,
                             SimulationResult, eq33_limits, learning_rate_matrix, simulate)
from ..core.stability import in_intervals, nu_critical, spectral_abscissa, stable_s_intervals
from .engine import Backend, iter_chunks, run_chunks
from .region import build_region_task

__all__ = [
    "SimulationDiverged",
    "ResolvedRun",
    "resolve_run",
    "resolve_cases",
    "run_cases",
    "case_metrics",
    "finite_or_none",
    "PointTask",
    "evaluate_point",
    "VerifyCase",
    "VerifyBoundary",
    "VerifySkip",
    "VerifyResult",
    "run_verify",
    "TransientTask",
    "TransientResult",
    "evaluate_transient_batch",
    "run_transient",
    "transient_metrics",
    "frozen_delay_margin",
    "TRANSIENT_METRICS",
]


class SimulationDiverged(OcmSweepError):
    """A run blew up (norm above the divergence threshold or not finite); exit status 3.

    The computed part is kept (written before this is raised).
    """

    exit_code = 3


_KEYMAP = {"delay": "tau", "gamma_x": "gamma_x", "gamma_y": "gamma_y", "nu_x": "nu_x",
           "nu_y": "nu_y", "gamma_scale": "gamma_scale", "x0": "x0", "x_hat0": "x_hat0",
           "limits": "limits", "command": "command", "t_final": "t_final", "dt": "dt",
           "step_safety": "step_safety", "record_every": "record_every",
           "observer_input": "observer_input", "method": "method", "rtol": "rtol",
           "atol": "atol"}


# ---- resolution ----------------------------------------------------------------------------


@dataclass(frozen=True)
class ResolvedRun:
    """One fully resolved simulation.

    Attributes
    ----------
    name : str
    key : str
        Config path of the run (``simulation.cases.2``) for error messages.
    design : OcmDesign
    plant : LinearModel
        True plant with the run's perturbation.
    kwargs : dict
        Keyword arguments of :func:`ocmsweep.core.simulate.simulate` (without design/plant).
    allow_divergence : bool
    params : dict
        JSON-ready summary of the run's parameters.
    """

    name: str
    key: str
    design: OcmDesign
    plant: LinearModel
    kwargs: dict
    allow_divergence: bool
    params: dict = field(default_factory=dict)

    def with_(self, **kw) -> "ResolvedRun":
        """A copy with some :func:`simulate` keyword arguments replaced.

        ``params`` follows scalar ``nu_x``, ``nu_y``, ``gamma_scale`` and ``delay`` (as
        ``tau``); batch arrays replace the keyword arguments only.

        Parameters
        ----------
        **kw
            Keyword arguments of :func:`ocmsweep.core.simulate.simulate` (``nu_x``, ``nu_y``,
            ``gamma_scale``, ``delay`` [s], ``x0``, ``t_final`` [s], ...) to replace.

        Returns
        -------
        ResolvedRun
            A new run; this one is unchanged.

        Examples
        --------
        >>> from ocmsweep.config.spec import parse_config
        >>> cfg = parse_config({"name": "scalar_sim",      # Eqs. (19)-(20): x' = x - 3u, y = x
        ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
        ...     "simulation": {"defaults": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
        ...                                 "t_final": 2.0},
        ...                    "cases": [{"name": "mrac", "nu": 0.0},
        ...                              {"name": "ocm", "nu": 1.0, "tau": 0.01}]}})
        >>> run = resolve_cases(cfg)[1]
        >>> faster = run.with_(nu_x=2.0, nu_y=2.0, delay=0.02)
        >>> faster.params["nu_x"], faster.params["tau"], run.params["tau"]
        (2.0, 0.02, 0.01)
        """
        new = dict(self.kwargs)
        new.update(kw)
        params = dict(self.params)
        for k in ("nu_x", "nu_y", "gamma_scale"):
            if k in kw and np.ndim(kw[k]) == 0:
                params[k] = float(kw[k])
        if "delay" in kw:
            params["tau"] = float(kw["delay"])
        return ResolvedRun(self.name, self.key, self.design, self.plant, new,
                           self.allow_divergence, params)


class _DesignCache:
    """Designs of one config, per LTR ρ (Eq. 31); perturbations only change the plant."""

    def __init__(self, cfg: Config):
        self.cfg = cfg
        self.task = build_region_task(cfg)[0]
        self._designs = {}

    def design(self, rho, key):
        if rho not in self._designs:
            w = self.task.weights
            try:
                self._designs[rho] = design_ocm(self.task.model, Q_lqr=w.Q_lqr, R_lqr=w.R_lqr,
                                                Q_est=w.Q_est, R_est=w.R_est, Q_lyap=w.Q_lyap,
                                                rho=rho, G_x=w.G_x, A_ref=w.A_ref)
            except OcmSweepError as exc:
                raise exc.with_key(f"{key}.rho") from None
        return self._designs[rho]


def resolve_run(cfg: Config, merged: dict, *, name: str, key: str, base_dir=None,
                cache: Optional[_DesignCache] = None) -> ResolvedRun:
    """Resolve merged run settings (see :func:`ocmsweep.config.simulation.merge_runs`).

    Unset settings take the defaults (``t_final`` 10 s, ``tau`` 0, ``gamma_scale`` 1,
    ``nu_x`` = 0, ``nu_y`` = ``nu_x``, Γ = 0, ``x0`` = 0, fixed-step method, ...).  The design
    is the config's OCM design at the run's LTR ``rho`` (Eq. 31; an explicit ``rho: null``
    means none, unset means ``design.kalman.rho``); the plant is ``plant`` with the run's
    ``perturbation`` (replacing ``plant.perturbation``).  ``gamma_x``/``gamma_y`` become
    symmetric PSD matrices (Eqs. 6-7), masked by ``G_x Γ_x G_x`` when ``design.adapt_mask``
    is given (Eq. 50); limits (Eq. 33) and the command are built and checked against the
    model's shapes.

    Parameters
    ----------
    cfg : Config
        A validated config (``model``, ``plant``, ``design`` are used).
    merged : dict
        Run settings by :class:`~ocmsweep.config.simulation.RunSpec` field name, as from
        :func:`~ocmsweep.config.simulation.merge_runs` (``nu`` or ``nu_x``/``nu_y``,
        ``gamma_x``, ``tau`` [s], ``t_final`` [s], ``x0``, ``limits``, ``command``, ...).
    name : str
        Name of the run (the case name, ``"verify"``, ``"transient"``).
    key : str
        Config path of the run (``simulation.cases.0``); errors are keyed below it.
    base_dir : str or Path, optional
        Folder against which a relative command ``file`` is read (the config's folder).
    cache : optional
        Design cache of :func:`resolve_cases` (one design per ``rho`` shared by the cases of
        one config); default: a new one for this call.

    Returns
    -------
    ResolvedRun

    Raises
    ------
    ConfigError, DesignError
        With ``key`` naming the config path (``simulation.cases.0.gamma_x``): bad Γ, ``x0``
        or ``x_hat0`` sizes, ``gamma_y`` without ``K_y`` adaptation, limits or command not
        matching the model, an unreadable command file, a regulator started at x(0) = 0
        without a command (``<key>.x0``), or a failed design (``<key>.rho``).

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "scalar_sim",      # Eqs. (19)-(20): x' = x - 3u, y = x
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"defaults": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
    ...                                 "t_final": 2.0},
    ...                    "cases": [{"name": "mrac", "nu": 0.0},
    ...                              {"name": "ocm", "nu": 1.0, "tau": 0.01}]}})
    >>> from ocmsweep.config.simulation import RunSpec, merge_runs
    >>> merged = merge_runs(cfg.simulation.defaults, RunSpec(nu=0.5, tau=0.02))
    >>> run = resolve_run(cfg, merged, name="half", key="simulation.cases.0")
    >>> run.kwargs["nu_x"], run.kwargs["nu_y"], run.kwargs["delay"], run.kwargs["t_final"]
    (0.5, 0.5, 0.02, 2.0)
    >>> run.design.K_lqr, run.design.L           # the paper's k_lqr = 1.3874, l = 2.4142
    (array([[1.38742589]]), array([[2.41421356]]))
    """
    cache = cache or _DesignCache(cfg)
    task = cache.task
    model = task.model
    n, m, p = model.n_states, model.n_inputs, model.n_outputs
    spec = dict(RUN)                             # every setting left out: ocmsweep.defaults
    spec.update({k: v for k, v in merged.items() if v is not None or k == "rho"})
    rho = spec["rho"] if "rho" in spec else cfg.design.kalman.rho
    design = cache.design(rho, key)
    pert = dict(task.perturbation)
    if spec.get("perturbation") is not None:
        pert = spec["perturbation"].model_dump()
    plant = perturb(task.plant_base, **pert)
    n_p = plant.n_states

    if "nu" in spec:
        nu_x = nu_y = float(spec["nu"])
    else:
        nu_x = float(spec.get("nu_x", 0.0))
        nu_y = float(spec.get("nu_y", nu_x))
    Gx = learning_rate_matrix(spec.get("gamma_x", 0.0), n, f"{key}.gamma_x")
    Gy = learning_rate_matrix(spec.get("gamma_y", 0.0), p, f"{key}.gamma_y")
    if task.weights.G_x is not None:                 # Eq. (50): adapt only the masked states
        Gx = task.weights.G_x @ Gx @ task.weights.G_x
    if not cfg.design.adapt_y and np.any(Gy != 0):
        raise ConfigError("K_y is not adapted (design.adapt_y: false); remove gamma_y",
                          key=f"{key}.gamma_y")
    x0 = spec.get("x0")
    if x0 is None:
        x0 = np.zeros(n_p)
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (n_p,):
        raise ConfigError(f"must have {n_p} entries (plant states), got {x0.size}", key=f"{key}.x0")
    x_hat0 = spec.get("x_hat0")
    if x_hat0 is not None:
        x_hat0 = np.asarray(x_hat0, dtype=float)
        if x_hat0.shape != (n,):
            raise ConfigError(f"must have {n} entries (model states), got {x_hat0.size}",
                              key=f"{key}.x_hat0")
    limits = _limits(spec.get("limits"), m, f"{key}.limits")
    command = _command(spec.get("command"), design, n, n_p, m, f"{key}.command", base_dir)
    if command is None and not np.any(x0) and (x_hat0 is None or not np.any(x_hat0)):
        raise ConfigError("a regulator started at x(0) = 0 stays at 0: give a non-zero x0 "
                          "or a command", key=f"{key}.x0")
    kwargs = dict(t_final=float(spec["t_final"]), x0=x0, gamma_x=Gx, gamma_y=Gy, nu_x=nu_x,
                  nu_y=nu_y, gamma_scale=float(spec["gamma_scale"]),
                  adapt_y=cfg.design.adapt_y, x_hat0=x_hat0, delay=float(spec["tau"]),
                  limits=limits, command=command, observer_input=spec["observer_input"],
                  dt=spec.get("dt"), step_safety=float(spec["step_safety"]),
                  record_every=int(spec["record_every"]),
                  divergence_threshold=float(spec["divergence_threshold"]),
                  growth_fraction=float(spec["growth_fraction"]), method=spec["method"],
                  rtol=float(spec["rtol"]), atol=float(spec["atol"]))
    params = {"nu_x": nu_x, "nu_y": nu_y, "tau": float(spec["tau"]),
              "gamma_scale": float(spec["gamma_scale"]), "rho": rho,
              "gamma_x_norm": float(np.linalg.norm(Gx, 2)),
              "gamma_y_norm": float(np.linalg.norm(Gy, 2)), "perturbation": pert,
              "t_final": float(spec["t_final"]), "x0": x0.tolist()}
    return ResolvedRun(name=name, key=key, design=design, plant=plant, kwargs=kwargs,
                       allow_divergence=bool(spec["allow_divergence"]), params=params)


def _limits(spec, m, key) -> Optional[InputLimits]:
    if spec is None:
        return None
    try:
        if spec.eq33 is not None:
            e = spec.eq33
            if max(e.channels) >= m or min(e.channels) < 0:
                raise ConfigError(f"eq33 channels must be inputs 0..{m - 1}", key=f"{key}.eq33")
            return eq33_limits(m, e.channels, absolute=e.absolute, relative=e.relative,
                               mode=e.mode)
        chains = [RelativeChain(tuple(c.channels), tuple(np.atleast_1d(c.max_step).tolist()),
                                c.mode) for c in spec.chains]
        return InputLimits.build(m, lower=spec.lower, upper=spec.upper, bound=spec.bound,
                                 chains=chains)
    except DesignError as exc:
        raise DesignError(exc.message, key=key) from None


def _matrix(v, shape, key):
    a = np.asarray(v, dtype=float)
    if a.ndim <= 1 and 1 in shape and a.size == shape[0] * shape[1]:
        a = a.reshape(shape)
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise ConfigError(f"must be a finite {shape[0]}x{shape[1]} matrix, got shape {a.shape}",
                          key=key)
    return a


def _command(spec, design, n, n_p, m, key, base_dir) -> Optional[Command]:
    if spec is None:
        return None
    B_ref = design.model.B if spec.B_ref is None else np.asarray(spec.B_ref, dtype=float)
    if B_ref.ndim == 1:
        B_ref = B_ref.reshape(n, -1) if B_ref.size % n == 0 else B_ref
    if B_ref.ndim != 2 or B_ref.shape[0] != n or not np.all(np.isfinite(B_ref)):
        raise ConfigError(f"must be a finite matrix with {n} rows (model states)",
                          key=f"{key}.B_ref")
    q = B_ref.shape[1]
    inject = {}
    for name, shape in (("B_plant", (n_p, q)), ("B_obs", (n, q)), ("K_ff", (m, q))):
        v = getattr(spec, name)
        if v is not None:
            inject[name] = _matrix(v, shape, f"{key}.{name}")
    try:
        if spec.kind in ("step", "doublet"):
            amp = np.atleast_1d(np.asarray(spec.amplitude, dtype=float))
            if amp.shape != (q,) or not np.all(np.isfinite(amp)):
                raise ConfigError(f"needs {q} finite entries (columns of B_ref)",
                                  key=f"{key}.amplitude")
            if spec.kind == "step":
                return Command.step(amp, B_ref, t_start=spec.t_start, **inject)
            return Command.doublet(amp, spec.width, B_ref, t_start=spec.t_start, **inject)
        t, vals = _read_command_file(spec.file, q, f"{key}.file", base_dir)
        return Command.samples(t, vals, B_ref, **inject)
    except DesignError as exc:
        raise DesignError(exc.message, key=key) from None


def _read_command_file(name, q, key, base_dir):
    path = Path(name)
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    text = read_text(path, key=key, max_bytes=MAX_COMMAND_FILE_BYTES, what="command file")
    rows = []
    for i, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = [p for p in line.replace(",", " ").replace(";", " ").split()]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            if not rows:          # a header line
                continue
            raise ConfigError(f"line {i}: not a number in {line!r}", key=key) from None
        rows.append((i, vals))
    if not rows:
        raise ConfigError("the command file has no samples", key=key)
    widths = {len(v) for _, v in rows}
    if len(widths) != 1:
        raise ConfigError("rows have different numbers of columns", key=key)
    width = widths.pop()
    if width != q + 1:
        raise ConfigError(f"has {width - 1} channel column(s) after the time column; the "
                          f"command needs {q} (columns of B_ref)", key=key)
    data = np.array([v for _, v in rows])
    bad = ~np.isfinite(data).all(axis=1)
    if bad.any():
        line = rows[int(np.flatnonzero(bad)[0])][0]
        raise ConfigError(f"line {line}: non-finite value (nan or inf)", key=key)
    if np.any(np.diff(data[:, 0]) <= 0):
        raise ConfigError("sample times (first column) must be strictly increasing", key=key)
    return data[:, 0], data[:, 1:]


def _simulate(run: ResolvedRun, **override) -> SimulationResult:
    kw = dict(run.kwargs)
    kw.update(override)
    try:
        return simulate(run.design, run.plant, **kw)
    except DesignError as exc:
        k = exc.key or ""
        if k.startswith("simulate."):
            k = f"{run.key}.{_KEYMAP.get(k[len('simulate.'):], k[len('simulate.'):])}"
        raise DesignError(exc.message, key=k or run.key) from None


# ---- simulate -----------------------------------------------------------------------------


def resolve_cases(cfg: Config, *, nu=None, tau=None, gamma_scale=None,
                  base_dir=None) -> list[ResolvedRun]:
    """The ``simulation`` cases of a config with the command-line overrides applied.

    Each case is ``simulation.defaults`` merged with the case
    (:func:`~ocmsweep.config.simulation.merge_runs`), then the overrides, then resolved by
    :func:`resolve_run` (key ``simulation.cases.<i>``); one design per LTR ``rho`` is shared.

    Parameters
    ----------
    cfg : Config
        A validated config with a ``simulation`` section.
    nu : float, optional
        ``--nu``: sets ``nu_x = nu_y = nu`` (>= 0) in every case.
    tau : float, optional
        ``--tau``: input delay [s] (>= 0) in every case.
    gamma_scale : float, optional
        ``--gamma-scale``: factor (>= 0) on both learning rates in every case.
    base_dir : str or Path, optional
        Folder of the config, for relative command files.

    Returns
    -------
    list of ResolvedRun
        In case order.

    Raises
    ------
    ConfigError
        ``simulation`` when the section is missing; ``--nu``/``--tau``/``--gamma-scale`` for
        a value that is not finite and >= 0; any error of :func:`resolve_run`.

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "scalar_sim",      # Eqs. (19)-(20): x' = x - 3u, y = x
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"defaults": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
    ...                                 "t_final": 2.0},
    ...                    "cases": [{"name": "mrac", "nu": 0.0},
    ...                              {"name": "ocm", "nu": 1.0, "tau": 0.01}]}})
    >>> runs = resolve_cases(cfg)
    >>> [(r.name, r.params["nu_x"], r.params["tau"]) for r in runs]
    [('mrac', 0.0, 0.0), ('ocm', 1.0, 0.01)]
    >>> [r.params["nu_x"] for r in resolve_cases(cfg, nu=0.5)]
    [0.5, 0.5]
    """
    if cfg.simulation is None:
        raise ConfigError("the config has no 'simulation' section (cases to run)",
                          key="simulation")
    for name, v, lo in (("--nu", nu, 0.0), ("--tau", tau, 0.0), ("--gamma-scale", gamma_scale, 0.0)):
        if v is not None and not (math.isfinite(v) and v >= lo):
            raise ConfigError(f"must be a finite number >= {lo:g}, got {v}", key=name)
    cache = _DesignCache(cfg)
    runs = []
    for i, case in enumerate(cfg.simulation.cases):
        merged = merge_runs(cfg.simulation.defaults, case)
        if nu is not None:
            merged.pop("nu_x", None)
            merged.pop("nu_y", None)
            merged["nu"] = nu
        if tau is not None:
            merged["tau"] = tau
        if gamma_scale is not None:
            merged["gamma_scale"] = gamma_scale
        runs.append(resolve_run(cfg, merged, name=case.name, key=f"simulation.cases.{i}",
                                base_dir=base_dir, cache=cache))
    return runs


def run_cases(runs: list[ResolvedRun],
              progress: Optional[Callable[[int, int], None]] = None, *,
              jobs: int = API_JOBS, check: bool = True) -> list[SimulationResult]:
    """Simulate each resolved case (one :func:`simulate` call per case), in case order.

    With ``jobs`` > 1 the cases run in that many worker processes (one case per chunk, the
    same pure function, so the results are identical); ``progress(done, total)`` per case.
    With ``check`` each fixed-step case is also run at half its step; that run is returned
    and :attr:`SimulationResult.convergence` compares its metrics (:func:`case_metrics`)
    with those of the run at the full step (``dt_check = 2 dt``).

    Parameters
    ----------
    runs : list of ResolvedRun
        The cases (from :func:`resolve_cases`).
    progress : callable, optional
        ``progress(done, total)`` in cases.
    jobs : int
        Worker processes (1: in this process).
    check : bool
        Rerun each case at half its step (``--no-check`` turns this off).

    Returns
    -------
    list of SimulationResult
        One single-member result per case, in case order (a diverged run is returned, not
        raised; see :func:`ocmsweep.workflows.simulate.simulation_summary`).

    Raises
    ------
    DesignError
        When :func:`ocmsweep.core.simulate.simulate` refuses a run (keyed by the case's
        config path).

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "scalar_sim",      # Eqs. (19)-(20): x' = x - 3u, y = x
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"defaults": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
    ...                                 "t_final": 2.0},
    ...                    "cases": [{"name": "mrac", "nu": 0.0},
    ...                              {"name": "ocm", "nu": 1.0, "tau": 0.01}]}})
    >>> results = run_cases(resolve_cases(cfg))
    >>> [(r.n_steps, bool(r.growth_rate[0] < 0)) for r in results]
    [(200, True), (400, True)]
    """
    if jobs > 1 and len(runs) > 1:
        return run_chunks(_case_item, bool(check), list(runs), backend=Backend("loky", jobs),
                          chunk_size=1, progress=progress)
    out = []
    for i, run in enumerate(runs):
        out.append(_case_item(bool(check), run))
        if progress:
            progress(i + 1, len(runs))
    return out


def case_metrics(res: SimulationResult) -> dict:
    """The metrics of a single-member result compared under step refinement.

    Parameters
    ----------
    res : SimulationResult

    Returns
    -------
    dict
        ``diverged`` and, for a run that did not diverge, ``growth_rate`` [1/s],
        ``max_abs_output``, ``final_gain_norm``, ``frozen_abscissa`` [1/s]; for a diverged
        run only ``diverged_time`` [s] (the values read at the blow-up are not metrics).

    Examples
    --------
    See :func:`run_cases`.
    """
    if res.diverged[0]:          # what is read at the blow-up is no metric: verdict and time
        return {"diverged": True, "diverged_time": res.diverged_time[0]}
    return {"diverged": False, "growth_rate": res.growth_rate[0],
            "max_abs_output": res.max_abs_output[0], "final_gain_norm": res.final_gain_norm[0],
            "frozen_abscissa": res.frozen_abscissa[0]}


def _case_item(check, run: ResolvedRun) -> SimulationResult:
    """Worker of :func:`run_cases` (module level: pickled to the processes)."""
    res = _simulate(run)
    if not check or res.method != "fixed":
        return res
    # the reported run is the one at half the step; the run at the step is its check
    every = int(run.kwargs.get("record_every", 1))
    fine = _simulate(run, dt=res.dt / 2, record_every=2 * every)
    # rates and abscissae near zero: relative to at least 0.01 1/s
    conv = compare_metrics(case_metrics(fine), case_metrics(res), dt=fine.dt, dt_check=res.dt,
                           floors={"growth_rate": 0.01, "frozen_abscissa": 0.01})
    return dataclasses.replace(fine, convergence=conv)


# ---- verify -------------------------------------------------------------------------------


@dataclass(frozen=True)
class PointTask:
    """One resolved run for the verify workers (explicit, picklable).

    Attributes
    ----------
    run : ResolvedRun
    tolerance : float
        Growth rate [1/s] at or above which a run counts as unstable (``verify.tolerance``).
    check : bool
        Also run each batch at half its step, report that run and the per-member change
        (``step_change``; docs/simulation.md).
    """

    run: ResolvedRun
    tolerance: float = 0.0
    check: bool = False


def evaluate_point(task: PointTask, params: dict) -> dict:
    """Simulate ``task.run`` with ``params`` overriding :func:`simulate` arguments.

    ``params`` may carry batch vectors (``nu_x``, ``x0`` rows); returns per-member metrics and
    the final gains (for the frozen-gain check).  The worker function of :func:`run_verify`.

    Parameters
    ----------
    task : PointTask
        The resolved run.
    params : dict
        Keyword arguments of :func:`ocmsweep.core.simulate.simulate` replacing the run's
        (``nu_x``, ``nu_y``, ``delay`` [s], ``x0`` of shape ``(b, n_p)``, ...).

    Returns
    -------
    dict
        Arrays of shape ``(b,)``: ``growth_rate`` [1/s], ``diverged``, ``stable`` (not
        diverged and growth rate below ``task.tolerance``), ``diverged_time`` [s],
        ``diverged_norm``, ``frozen_abscissa`` [1/s], ``final_gain_norm``,
        ``max_abs_output``, ``t_end`` [s] (last finite sample); ``K_x`` ``(b, m, n)`` and
        ``K_y`` ``(b, m, p)`` at that sample; ``dt`` [s] (a float).  With ``task.check``
        (fixed-step engine) these are of the run at half the step, and ``dt_check`` [s]
        (the step of the first run) and ``step_change`` (per member, the largest relative
        change of ``growth_rate``, ``frozen_abscissa`` and ``final_gain_norm`` against that
        run; ``inf`` where ``diverged`` or ``stable`` flips; 0 where both diverged) and
        ``step_changes`` (that change per metric and verdict, by name) are added.

    Raises
    ------
    DesignError
        When the simulator refuses the settings (keyed by the run's config path).

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "scalar_sim",      # Eqs. (19)-(20): x' = x - 3u, y = x
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"defaults": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
    ...                                 "t_final": 2.0},
    ...                    "cases": [{"name": "mrac", "nu": 0.0},
    ...                              {"name": "ocm", "nu": 1.0, "tau": 0.01}]}})
    >>> import numpy as np
    >>> task = PointTask(resolve_cases(cfg)[1])
    >>> m = evaluate_point(task, {"nu_x": np.array([0.5, 1.0]), "nu_y": np.array([0.5, 1.0])})
    >>> m["growth_rate"].shape, m["K_x"].shape, m["diverged"]
    ((2,), (2, 1, 1), array([False, False]))
    """
    res = _simulate(task.run, **params)
    m = _point_metrics(res, task.tolerance)
    if task.check and res.method == "fixed":    # report the half-step run, check against res
        every = int(params.get("record_every", task.run.kwargs.get("record_every", 1)))
        fine = _simulate(task.run, **dict(params, dt=res.dt / 2, record_every=2 * every))
        coarse, m = m, _point_metrics(fine, task.tolerance)
        changes = {}
        m["step_change"] = _point_changes(m, coarse, VERIFY_FLOORS, VERIFY_VERDICTS, changes)
        m["step_changes"] = changes
        m["dt_check"] = res.dt
    return m


def _point_metrics(res: SimulationResult, tolerance: float) -> dict:
    idx = np.arange(res.growth_rate.size)
    last = np.array([np.flatnonzero(np.isfinite(res.x[i, :, 0]))[-1]
                     if np.isfinite(res.x[i, :, 0]).any() else 0 for i in idx])
    with np.errstate(invalid="ignore"):
        stable = ~np.asarray(res.diverged, dtype=bool) & (res.growth_rate < tolerance)
    return {"growth_rate": res.growth_rate, "diverged": res.diverged, "stable": stable,
            "diverged_time": res.diverged_time, "diverged_norm": res.diverged_norm,
            "frozen_abscissa": res.frozen_abscissa, "final_gain_norm": res.final_gain_norm,
            "max_abs_output": res.max_abs_output, "K_x": res.K_x[idx, last],
            "K_y": res.K_y[idx, last], "t_end": res.t[last], "dt": res.dt}


#: Metrics of a verify run compared under step refinement, with the floor of their relative
#: change (rates relative to at least 0.01 1/s, as for the simulation cases).
VERIFY_FLOORS = (("growth_rate", 0.01), ("frozen_abscissa", 0.01), ("final_gain_norm", 1e-12))

#: Verdicts of a verify run that must not change under step refinement.
VERIFY_VERDICTS = ("diverged", "stable")

#: What a searched bracket rests on, compared at its simulated ends: the verdicts and the
#: growth rate they come from (the ends' gains and frozen loops are not reported).
BRACKET_CHECKED = ("growth_rate",) + VERIFY_VERDICTS


def frozen_delay_margin(design: OcmDesign, plant: LinearModel, K_x, K_y, *,
                        method: str = "auto") -> Optional[float]:
    """Delay margin [s] of the loop with the adaptive gains frozen, delay at both inputs.

    ``X = [x; x̂]``, ``X' = A_0 X + B_u u(t - τ)``, ``u = K_u X`` with
    ``A_0 = [[A_p, 0], [L C_p, A_c - L C_c]]``, ``B_u = [B_p; B_c + L ΔD]`` and
    ``K_u = [K_y C_p, K_lqr + K_x - K_y C_c]`` (as the simulator: plant and observer both
    receive ``u(t - τ)``).  ``None`` when ``K_y ΔD ≠ 0`` (a neutral delay equation);
    0 when unstable without delay; ``inf`` when stable for every delay.

    Parameters
    ----------
    design : OcmDesign
        The design (model ``A_c, B_c, C_c``, ``K_lqr``, ``L``).
    plant : LinearModel
        The true plant ``A_p, B_p, C_p, D_p``.
    K_x : array_like, shape (m, n_c)
        Frozen adaptive state gain (reshaped to that shape).
    K_y : array_like, shape (m, p)
        Frozen adaptive output gain.
    method : {"auto", "pencil", "frequency"}
        Method of :func:`ocmsweep.core.delay.delay_margin`.

    Returns
    -------
    float or None
        The delay margin [s]; ``None`` also when a gain is not finite.

    Examples
    --------
    With zero adaptive gains the loop is the baseline LQG loop of the scalar system
    (Eqs. 19-20, ``k_lqr`` = 1.3874, ``l`` = 2.4142).  Independently: its loop gain
    ``G(jω) = K_u (jωI - A_0)^{-1} B_u`` crosses ``|G| = 1`` at ω = 4.0404 rad/s with phase
    1.3282 rad, and 1.3282 / 4.0404 = 0.32873 s.

    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "scalar_sim",      # Eqs. (19)-(20): x' = x - 3u, y = x
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"defaults": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
    ...                                 "t_final": 2.0},
    ...                    "cases": [{"name": "mrac", "nu": 0.0},
    ...                              {"name": "ocm", "nu": 1.0, "tau": 0.01}]}})
    >>> run = resolve_cases(cfg)[0]
    >>> round(frozen_delay_margin(run.design, run.plant, [[0.0]], [[0.0]]), 5)
    0.32873
    """
    mdl = design.model
    K_x = np.asarray(K_x, dtype=float).reshape(mdl.n_inputs, mdl.n_states)
    K_y = np.asarray(K_y, dtype=float).reshape(mdl.n_inputs, mdl.n_outputs)
    dD = plant.D - mdl.D
    if np.any(K_y @ dD != 0) or not (np.all(np.isfinite(K_x)) and np.all(np.isfinite(K_y))):
        return None
    n_p = plant.n_states
    A0 = np.block([[plant.A, np.zeros((n_p, mdl.n_states))],
                   [design.L @ plant.C, mdl.A - design.L @ mdl.C]])
    B_u = np.vstack([plant.B, mdl.B + design.L @ dD])
    K_u = np.hstack([K_y @ plant.C, design.K_lqr + K_x - K_y @ mdl.C])
    return float(delay_margin(A0, B_u=B_u, K_u=K_u, method=method).tau)


@dataclass(frozen=True)
class VerifyCase:
    """One simulated point of ``verify``: a predicted boundary times a factor, one amplitude.

    Attributes
    ----------
    parameter : {"nu", "tau"}
        What is varied: ν on ``nu_x = nu_y`` (no delay) or the input delay τ [s] at ``nu``.
    value : float
        The simulated ν or τ [s].
    predicted_stable : bool
        The asymptotic prediction (exact intervals of A_cl∞, Eq. 18; or τ < t_d, Eq. 22).
    growth_rate : float or None
        Envelope growth rate [1/s] of the run.
    verdict : {"agrees", "conservative", "failed"}
    boundary : float
        The predicted boundary (critical ν, or t_d [s]).
    factor, amplitude, t_final : float
        ``value / boundary``, the multiple of ``x0``, the run length [s].
    nu, tau : float
        ν and τ [s] of the run.
    measured_stable, diverged : bool
    frozen_abscissa : float or None
        Spectral abscissa [1/s] of the loop with the final gains frozen.
    frozen_stable : bool or None
        Whether that frozen loop is stable (for τ cases: ``τ < frozen_delay_margin``).
    final_gain_norm : float or None
    predicted_abscissa : float or None
        ν cases: spectral abscissa [1/s] of A_cl∞ at ``value``.
    omega_predicted : float or None
        τ cases: the crossing frequency [rad/s] of the delay margin.
    frozen_delay_margin : float or None
        τ cases: the delay margin [s] of the frozen loop.
    dt : float or None
        Step [s] of the reported run (the error-controlled engine: its sample step).
    convergence : Convergence or None
        The reported run (at half the step) against the same run at ``dt_check = 2 dt``:
        the largest relative change of ``growth_rate``, ``frozen_abscissa`` and
        ``final_gain_norm`` (inf where the measured verdict or ``diverged`` flips);
        ``None`` when not checked (``--no-check``, the error-controlled engine).
    """

    parameter: str
    value: float
    predicted_stable: bool
    growth_rate: Optional[float]
    verdict: str
    boundary: float
    factor: float
    amplitude: float
    t_final: float
    nu: float
    tau: float
    measured_stable: bool
    diverged: bool
    frozen_abscissa: Optional[float]
    frozen_stable: Optional[bool]
    final_gain_norm: Optional[float]
    predicted_abscissa: Optional[float] = None
    omega_predicted: Optional[float] = None
    frozen_delay_margin: Optional[float] = None
    dt: Optional[float] = None
    convergence: Optional[Convergence] = None

    @property
    def converged(self) -> Optional[bool]:
        """Whether the step check passed (``None``: not checked)."""
        return None if self.convergence is None else bool(self.convergence.converged)

    def to_dict(self) -> dict:
        """The JSON form (``docs/json/verify.schema.json``): the fields of its kind only."""
        keys = ["parameter", "value", "predicted_stable", "growth_rate", "verdict", "boundary",
                "factor", "amplitude", "t_final", "nu", "tau", "measured_stable", "diverged"]
        keys += (["predicted_abscissa", "frozen_abscissa", "frozen_stable", "final_gain_norm"]
                 if self.parameter == "nu" else
                 ["omega_predicted", "frozen_abscissa", "frozen_delay_margin", "frozen_stable",
                  "final_gain_norm"])
        d = {k: getattr(self, k) for k in keys}
        d["dt"] = self.dt
        d["convergence"] = None if self.convergence is None else self.convergence.to_dict()
        return d


@dataclass(frozen=True)
class VerifyBoundary:
    """The simulated bracket of one predicted boundary (per amplitude).

    Attributes
    ----------
    parameter : {"nu", "tau"}
    predicted : float
        The predicted boundary (critical ν, or t_d [s]).
    amplitude, t_final : float
    simulated_last_stable : float
        The last simulated value that was stable (walking into the predicted-unstable side).
    simulated_first_unstable : float or None
        The first that was not (None: stable up to the search limit).
    ratio_lower, ratio_upper : float, float or None
        The same as ratios to ``predicted`` (≥ 1, towards the unstable side).
    unstable_side : {"above", "below"}
    nu : float or None
        τ boundaries: the ν of the delay margin.
    convergence : Convergence or None
        The simulated ends of the bracket (last stable, first unstable) each run at their
        step and at half of it: the end with the larger change of its verdicts and growth
        rate (inf: its verdict flips, the bracket does not hold under refinement); ``None``
        when not checked.
    """

    parameter: str
    predicted: float
    amplitude: float
    t_final: float
    simulated_last_stable: float
    simulated_first_unstable: Optional[float]
    ratio_lower: float
    ratio_upper: Optional[float]
    unstable_side: str
    nu: Optional[float] = None
    convergence: Optional[Convergence] = None

    @property
    def converged(self) -> Optional[bool]:
        """Whether the step check of the bracket passed (``None``: not checked)."""
        return None if self.convergence is None else bool(self.convergence.converged)

    def to_dict(self) -> dict:
        """The JSON form (``nu`` only for τ boundaries)."""
        d = {k: getattr(self, k) for k in ("parameter", "predicted", "amplitude", "t_final",
                                            "simulated_last_stable", "simulated_first_unstable",
                                            "ratio_lower", "ratio_upper", "unstable_side")}
        if self.nu is not None:
            d["nu"] = self.nu
        d["convergence"] = None if self.convergence is None else self.convergence.to_dict()
        return d


@dataclass(frozen=True)
class VerifySkip:
    """A ``tau_at_nu`` point without a finite delay margin.

    Attributes
    ----------
    parameter : str
        Always ``"tau"``.
    nu : float
    status : str
        The delay-margin status (``unstable_at_zero`` or ``infinite``).
    reason : str
    """

    parameter: str
    nu: float
    status: str
    reason: str

    def to_dict(self) -> dict:
        """The JSON form."""
        return {"parameter": self.parameter, "nu": self.nu, "status": self.status,
                "reason": self.reason}


@dataclass(frozen=True)
class VerifyResult:
    """Comparisons of simulations with the asymptotic predictions.

    Attributes
    ----------
    name : str
    config_yaml : str
    cases : list of VerifyCase
        One per (boundary, factor, amplitude).
    boundaries : list of VerifyBoundary
        Per predicted boundary and amplitude: the simulated boundary bracket and the ratio
        simulated / predicted.
    skipped : list of VerifySkip
        ν points of ``tau_at_nu`` without a finite delay margin, with the reason.
    tolerance : float
        Growth rate [1/s] at or above which a run counted as unstable.
    """

    name: str
    config_yaml: str
    cases: list
    boundaries: list
    skipped: list
    tolerance: float = 0.0

    @property
    def n_failed(self) -> int:
        """Comparisons predicted stable that were not."""
        return sum(c.verdict == "failed" for c in self.cases)

    @property
    def n_not_converged(self) -> int:
        """Comparisons and searched boundaries whose step check changed them by more than
        1 % (or flipped a verdict)."""
        return sum(c.converged is False for c in self.cases + self.boundaries)


def _verdict(predicted_stable: bool, measured_stable: bool) -> str:
    if predicted_stable == measured_stable:
        return "agrees"
    return "conservative" if measured_stable else "failed"


def run_verify(cfg: Config, *, base_dir=None, jobs: int = JOBS,
               progress: Optional[Callable[[int, int], None]] = None,
               check: bool = True) -> VerifyResult:
    """Simulate at ``factors`` × each predicted boundary and classify the outcomes.

    ν boundaries (critical ν on ``nu_x = nu_y``, exact intervals of A_cl∞, Eq. 18) are
    simulated without delay; delay margins t_d (Eq. 22, delay at plant and observer inputs,
    as the simulator) at the ``tau_at_nu`` points.  A run counts as stable when it did not
    diverge and its envelope growth rate is below ``verify.tolerance``.  The search then
    walks from each boundary into the predicted-unstable side (up to ``max_factor``) to find
    where the simulation itself becomes unstable, per amplitude.  The run is
    ``simulation.defaults`` merged with ``verify.run``.  A verdict is ``agrees`` when
    prediction and simulation match, ``conservative`` when predicted unstable but simulated
    stable, ``failed`` when predicted stable but simulated unstable.

    Parameters
    ----------
    cfg : Config
        A validated config with a ``verify`` section.
    base_dir : str or Path, optional
        Folder of the config, for relative command files.
    jobs : int
        Worker processes for the τ points (>= 1).
    progress : callable, optional
        ``progress(done, total)`` in boundaries (critical ν values plus ``tau_at_nu``
        points).
    check : bool
        Run every comparison also at half its step and report that run; each case's
        ``convergence`` compares the two (growth rate, the measured verdict, frozen
        abscissa, final gain norm; docs/simulation.md).  The search itself runs at the
        step; the simulated ends of each bracket are run again with the check
        (:attr:`VerifyBoundary.convergence`).

    Returns
    -------
    VerifyResult

    Raises
    ------
    ConfigError
        ``verify`` when the section is missing, ``--jobs`` < 1, or any error of
        :func:`resolve_run` (keys below ``verify.run``); ``verify.tau_at_nu.<k>`` when a
        delay margin cannot be computed.

    Examples
    --------
    The scalar system's delay margin at ν = 1 (Fig. 2, ``configs/scalar_sim.yaml``:
    t_d = 0.141325 s) checked at 0.8 and 1.25 t_d with Γ = 1e6 for 2 s:

    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "scalar_verify",
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "verify": {"run": {"gamma_x": 1.0e6, "gamma_y": 1.0e6, "x0": [1.0], "t_final": 2.0},
    ...                "tau_at_nu": [1.0], "factors": [0.8, 1.25], "search": {"enabled": False}}})
    >>> r = run_verify(cfg, jobs=1)
    >>> [(c.parameter, round(c.boundary, 6), c.predicted_stable, c.verdict) for c in r.cases]
    [('tau', 0.141325, True, 'agrees'), ('tau', 0.141325, False, 'agrees')]
    >>> r.n_failed, r.skipped
    (0, [])
    """
    vs: VerifySpec = cfg.verify
    if vs is None:
        raise ConfigError("the config has no 'verify' section", key="verify")
    if jobs < 1:
        raise ConfigError(f"must be >= 1, got {jobs}", key="--jobs")
    merged = merge_runs(cfg.simulation.defaults if cfg.simulation else None, vs.run)
    run = resolve_run(cfg, merged, name="verify", key="verify.run", base_dir=base_dir)
    design, plant = run.design, run.plant
    adapt_y = cfg.design.adapt_y
    x0 = run.kwargs["x0"]
    amps = np.asarray(vs.amplitudes, dtype=float)
    tol = float(vs.tolerance)
    backend = Backend("loky", jobs=jobs)
    cl = asymptotic_closed_loop(design, plant)
    si = stable_s_intervals(cl.F_0, cl.U, cl.Vt)
    a_ref = float(spectral_abscissa(design.A_ref))

    def nu_pred(nu):
        s = s_from_nu(nu, nu, adapt_y=adapt_y)
        return bool(in_intervals(np.asarray(s), si.intervals)) and a_ref < 0

    def nu_abscissa(nu):
        return float(spectral_abscissa(cl.reduced(float(s_from_nu(nu, nu, adapt_y=adapt_y)))))

    cases, bounds, skipped = [], [], []
    t_final = run.kwargs["t_final"]

    def stable_of(m, j):
        return bool(m["stable"][j])

    # -- ν boundaries: one batch (values × amplitudes) per round, no delay
    crit = nu_critical(si.boundaries, adapt_y=adapt_y) if vs.nu_boundaries else np.empty(0)
    nu_search = PointTask(run.with_(delay=0.0), tolerance=tol)
    nu_task = dataclasses.replace(nu_search, check=bool(check))
    for b_i, nu_c in enumerate(crit):
        vals = np.array([f * nu_c for f in vs.factors])
        m = _nu_batch(nu_task, vals, amps, x0)
        for i, v in enumerate(vals):
            pred = nu_pred(v)
            for a_i, amp in enumerate(amps):
                j = i * amps.size + a_i
                meas = stable_of(m, j)
                frozen_stable = bool(m["frozen_abscissa"][j] < 0)
                cases.append(VerifyCase(
                    parameter="nu", value=float(v), predicted_stable=pred,
                    growth_rate=finite_or_none(m["growth_rate"][j]),
                    verdict=_verdict(pred, meas),
                    boundary=float(nu_c), factor=float(vs.factors[i]),
                    amplitude=float(amp), t_final=float(t_final), nu=float(v),
                    tau=0.0, measured_stable=meas, diverged=bool(m["diverged"][j]),
                    predicted_abscissa=nu_abscissa(v),
                    frozen_abscissa=finite_or_none(m["frozen_abscissa"][j]),
                    frozen_stable=frozen_stable,
                    final_gain_norm=finite_or_none(m["final_gain_norm"][j]),
                    **_step_of(m, j)))
        if vs.search.enabled:
            up = not nu_pred(nu_c * 1.001)              # unstable side above the boundary
            others = np.delete(crit, b_i)
            lim = vs.search.max_factor
            if others.size:                              # stay before the next boundary
                nxt = others[others > nu_c] if up else others[others < nu_c]
                if nxt.size:
                    lim = min(lim, math.sqrt((nxt.min() if up else nxt.max()) / nu_c) ** (1 if up else -1))

            def eval_nu(factors):
                v = nu_c * (factors if up else 1.0 / factors)
                mm = _nu_batch(nu_search, v, amps, x0)
                return [[stable_of(mm, i * amps.size + a) for a in range(amps.size)]
                        for i in range(len(factors))]

            def check_nu(f, a):
                v = np.array([nu_c * (f if up else 1.0 / f)])
                mm = evaluate_point(nu_task, {"nu_x": v, "nu_y": v, "x0": amps[a] * x0[None, :]})
                return _step_of(mm, 0)["convergence"]

            for a_i, br in enumerate(_search(eval_nu, lim, vs.search, amps.size)):
                conv = _bracket_convergence(check_nu, br, a_i) if check else None
                bounds.append(_bound_entry("nu", nu_c, None, amps[a_i], t_final, br, up, conv))
        if progress:
            progress(b_i + 1, crit.size + len(vs.tau_at_nu))

    # -- delay margins: one simulation per τ (amplitudes batched), τ points in parallel
    for k, nu_d in enumerate(vs.tau_at_nu):
        ny = nu_d if adapt_y else np.inf
        try:
            dm = delay_margin_ocm(design, plant, nu_d, ny, at="both", method=cfg.delay.method,
                                  adapt_y=adapt_y, max_pencil_states=cfg.delay.max_pencil_states)
        except OcmSweepError as exc:
            raise exc.with_key(f"verify.tau_at_nu.{k}") from None
        if dm.status != "finite":
            skipped.append(VerifySkip(
                parameter="tau", nu=float(nu_d), status=dm.status,
                reason="unstable without delay" if dm.status == "unstable_at_zero"
                else "stable for every delay (no finite t_d)"))
            continue
        td = dm.tau
        base = run.with_(nu_x=float(nu_d), nu_y=float(nu_d))
        search = PointTask(base, tolerance=tol)
        task = dataclasses.replace(search, check=bool(check))
        taus = [f * td for f in vs.factors]
        outs = _tau_points(task, taus, amps, x0, backend)
        for i, (tau, m) in enumerate(zip(taus, outs)):
            pred = bool(tau < td)
            for a_i, amp in enumerate(amps):
                meas = stable_of(m, a_i)
                fdm = frozen_delay_margin(design, plant, m["K_x"][a_i], m["K_y"][a_i])
                cases.append(VerifyCase(
                    parameter="tau", value=float(tau), predicted_stable=pred,
                    growth_rate=finite_or_none(m["growth_rate"][a_i]),
                    verdict=_verdict(pred, meas),
                    boundary=float(td), factor=float(vs.factors[i]),
                    amplitude=float(amp), t_final=float(t_final), nu=float(nu_d),
                    tau=float(tau), measured_stable=meas,
                    diverged=bool(m["diverged"][a_i]),
                    omega_predicted=float(dm.omega),
                    frozen_abscissa=finite_or_none(m["frozen_abscissa"][a_i]),
                    frozen_delay_margin=finite_or_none(fdm),
                    frozen_stable=None if fdm is None else bool(tau < fdm),
                    final_gain_norm=finite_or_none(m["final_gain_norm"][a_i]),
                    **_step_of(m, a_i)))
        if vs.search.enabled:
            def eval_tau(factors):
                outs_ = _tau_points(search, [f * td for f in factors], amps, x0, backend)
                return [[stable_of(mm, a) for a in range(amps.size)] for mm in outs_]

            def check_tau(f, a):
                mm = _tau_points(task, [f * td], amps[a:a + 1], x0, backend)[0]
                return _step_of(mm, 0)["convergence"]

            for a_i, br in enumerate(_search(eval_tau, vs.search.max_factor, vs.search, amps.size)):
                conv = _bracket_convergence(check_tau, br, a_i) if check else None
                bounds.append(_bound_entry("tau", td, nu_d, amps[a_i], t_final, br, True, conv))
        if progress:
            progress(crit.size + k + 1, crit.size + len(vs.tau_at_nu))
    return VerifyResult(name=cfg.name, config_yaml=config_to_yaml(cfg), cases=cases,
                        boundaries=bounds, skipped=skipped, tolerance=tol)


def _bracket_convergence(check, bracket, a_i) -> Optional[Convergence]:
    """The step check of the simulated ends of a search bracket (the last stable and the
    first unstable factor, where simulated) on what the bracket rests on: the verdicts and
    the growth rate (:data:`BRACKET_CHECKED`); the end with the larger change."""
    lo, hi = bracket
    convs = [check(f, a_i) for f in (lo, hi) if f is not None]
    if not convs or any(c is None for c in convs):
        return None
    convs = [dataclasses.replace(c, changes={k: c.changes[k] for k in BRACKET_CHECKED},
                                 max_relative_change=max(c.changes[k] for k in BRACKET_CHECKED))
             for c in convs]
    worst = max(convs, key=lambda c: c.max_relative_change)
    return dataclasses.replace(worst, converged=bool(worst.max_relative_change
                                                     <= CONVERGENCE_RTOL))


def _step_of(m: dict, j: int) -> dict:
    """``dt`` and ``convergence`` of member ``j`` of an :func:`evaluate_point` batch."""
    if "step_change" not in m:
        return {"dt": float(m["dt"]), "convergence": None}
    ch = float(m["step_change"][j])
    return {"dt": float(m["dt"]),
            "convergence": Convergence(dt=float(m["dt"]), dt_check=float(m["dt_check"]),
                                       max_relative_change=ch,
                                       changes={k: float(v[j])
                                                for k, v in m["step_changes"].items()},
                                       converged=bool(ch <= CONVERGENCE_RTOL))}


def _nu_batch(task, vals, amps, x0):
    nu = np.repeat(np.asarray(vals, dtype=float), amps.size)
    rows = np.tile(amps, len(vals))[:, None] * x0[None, :]
    return evaluate_point(task, {"nu_x": nu, "nu_y": nu, "x0": rows})


def _tau_points(task, taus, amps, x0, backend):
    rows = amps[:, None] * x0[None, :]
    scen = [{"delay": float(t), "x0": rows} for t in taus]
    chunks = [[i] for i in range(len(scen))]
    out = [None] * len(scen)
    be = backend if len(scen) > 1 else Backend("loky", jobs=1)
    for cid, res in iter_chunks(evaluate_point, task, scen, chunks, list(range(len(chunks))), be):
        out[cid] = res[0]
    return out


def _search(evaluate, max_factor, spec, n_amp):
    """Per amplitude: ``(last stable factor, first unstable factor)`` beyond the boundary.

    Round 1 evaluates ``spec.points`` factors geometrically spaced in ``(1, max_factor]``;
    later rounds refine each bracket with ``spec.points`` more.  ``None`` as the second
    entry: stable up to ``max_factor``; ``None`` as the first: unstable right past 1.
    """
    lo = np.ones(n_amp)
    hi = np.full(n_amp, max_factor)
    found = np.zeros(n_amp, dtype=bool)
    first = np.ones(n_amp, dtype=bool)         # unstable already at the first point
    for r in range(spec.rounds):
        if r == 0:
            grid = np.geomspace(1.0, max_factor, spec.points + 1)[1:]
            st = evaluate(grid)
            for a in range(n_amp):
                col = [row[a] for row in st]
                bad = [i for i, s in enumerate(col) if not s]
                if bad:
                    found[a] = True
                    hi[a] = grid[bad[0]]
                    lo[a] = grid[bad[0] - 1] if bad[0] > 0 else 1.0
                    first[a] = bad[0] == 0
                else:
                    lo[a] = max_factor
                    first[a] = False
            continue
        todo = [a for a in range(n_amp) if found[a] and hi[a] / lo[a] > 1 + 1e-6]
        if not todo:
            break
        # amplitudes with the same bracket share one refinement grid (one evaluation)
        groups = {}
        for a in todo:
            groups.setdefault((lo[a], hi[a]), []).append(a)
        for (g_lo, g_hi), members in groups.items():
            grid = np.geomspace(g_lo, g_hi, spec.points + 2)[1:-1]
            st = evaluate(grid)
            for a in members:
                col = [row[a] for row in st]
                bad = [i for i, s in enumerate(col) if not s]
                if bad:
                    hi[a] = grid[bad[0]]
                    lo[a] = grid[bad[0] - 1] if bad[0] > 0 else g_lo
                else:
                    lo[a] = grid[-1]
    return [(None if (found[a] and first[a] and lo[a] == 1.0) else float(lo[a]),
             float(hi[a]) if found[a] else None) for a in range(n_amp)]


def _bound_entry(parameter, predicted, nu, amp, t_final, bracket, up, convergence=None):
    lo, hi = bracket
    sign = 1.0 if up else -1.0
    f_lo = 1.0 if lo is None else lo
    return VerifyBoundary(
        parameter=parameter, predicted=float(predicted), amplitude=float(amp),
        t_final=float(t_final), simulated_last_stable=float(predicted * f_lo ** sign),
        simulated_first_unstable=None if hi is None else float(predicted * hi ** sign),
        ratio_lower=float(f_lo), ratio_upper=None if hi is None else float(hi),
        unstable_side="above" if up else "below", nu=None if nu is None else float(nu),
        convergence=convergence)


# ---- transient ------------------------------------------------------------------------------

TRANSIENT_METRICS = {
    "peak_abs_u": ("1", "max |u| of the commanded input (Eq. 5) over time and channels"),
    "peak_abs_y": ("1", "max |y| over time and outputs"),
    "settling_time": ("s", "time after which |y - y_end| stays within settling_fraction of its "
                      "peak (inf: unstable or diverged)"),
    "control_activity": ("1", "RMS of the part of u above activity_frequency (FFT, Parseval)"),
    "final_gain_norm": ("1", "sqrt(|K_x|_F^2 + |K_y|_F^2) at the end"),
    "growth_rate": ("1/s", "envelope growth rate of |[x; x_hat]| over the last part"),
    "diverged": ("1", "1 where the run exceeded the divergence threshold"),
    "step_change": ("1", "largest relative change of the point's metrics (reported at half the "
                    "step) against the same batch at the full step (diverged points: 0 if "
                    "both diverge, inf if the verdict flips; NaN: not checked); above 0.01 the "
                    "point is not converged"),
}


@dataclass(frozen=True)
class TransientTask:
    """One transient grid's settings, passed explicitly to workers."""

    run: ResolvedRun
    settling_fraction: float
    activity_frequency: float
    check: bool = True


@dataclass(frozen=True)
class TransientResult:
    """Transient metrics over ``(tau, gamma_scale, nu)``.

    ``metrics[name]`` has shape ``(n_tau, n_gamma_scale, n_nu)`` (see :data:`TRANSIENT_METRICS`).
    """

    name: str
    config_yaml: str
    tau: np.ndarray
    gamma_scale: np.ndarray
    nu: np.ndarray
    metrics: dict
    settling_fraction: float
    activity_frequency: float
    n_batches: int
    params: dict


def transient_metrics(res: SimulationResult, *, settling_fraction: float,
                      activity_frequency: float, tracking: bool) -> dict:
    """Per-member transient metrics of a (batched) simulation (see :data:`TRANSIENT_METRICS`).

    Each member's samples are cut at its first non-finite sample.  ``settling_time`` is the
    sample after the last one with ``|y - y_ref|`` (max over outputs) above
    ``settling_fraction`` times its peak, with ``y_ref`` the final output when ``tracking``
    and 0 otherwise; ``inf`` when the run diverged, does not decay (growth rate >= 0) or is
    not settled by its end.  ``control_activity`` is the RMS (Parseval, one-sided FFT of the
    mean-removed ``u`` on the uniform samples) of the part above ``activity_frequency``;
    NaN with fewer than 4 samples.

    Parameters
    ----------
    res : SimulationResult
        A batch of ``b`` runs (``t``, ``y``, ``u`` and the per-member metrics).
    settling_fraction : float
        Fraction (0 < f < 1) of the peak deviation that counts as settled.
    activity_frequency : float
        Frequency [Hz] above which ``u`` counts as control activity (below the Nyquist
        frequency of the samples).
    tracking : bool
        Whether the run has a command (settle to the final value instead of to 0).

    Returns
    -------
    dict of str to ndarray
        One array of shape ``(b,)`` per key of :data:`TRANSIENT_METRICS` (``diverged`` as
        0.0/1.0).

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "scalar_sim",      # Eqs. (19)-(20): x' = x - 3u, y = x
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"defaults": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
    ...                                 "t_final": 2.0},
    ...                    "cases": [{"name": "mrac", "nu": 0.0},
    ...                              {"name": "ocm", "nu": 1.0, "tau": 0.01}]}})
    >>> import numpy as np
    >>> from ocmsweep.core.simulate import simulate
    >>> run = resolve_cases(cfg)[0]
    >>> kw = dict(run.kwargs, t_final=5.0, nu_x=np.array([0.0, 1.0]), nu_y=np.array([0.0, 1.0]))
    >>> res = simulate(run.design, run.plant, **kw)
    >>> m = transient_metrics(res, settling_fraction=0.02, activity_frequency=10.0,
    ...                       tracking=False)
    >>> m["settling_time"].round(4), m["peak_abs_y"].round(4), m["diverged"]
    (array([2.9093, 3.0358]), array([1.0583, 1.0591]), array([0., 0.]))

    Cross-check of the first member's settling time by hand:

    >>> y = np.abs(res.y[0, :, 0])
    >>> round(float(res.t[np.flatnonzero(y > 0.02 * y.max())[-1] + 1]), 4)
    2.9093
    """
    b = res.growth_rate.size
    t = res.t
    out = {k: np.full(b, np.nan) for k in TRANSIENT_METRICS}
    with np.errstate(all="ignore"):
        out["peak_abs_u"] = np.nanmax(np.abs(res.u), axis=(1, 2))
        out["peak_abs_y"] = np.nanmax(np.abs(res.y), axis=(1, 2))
    out["final_gain_norm"] = res.final_gain_norm.astype(float)
    out["growth_rate"] = res.growth_rate.astype(float)
    out["diverged"] = res.diverged.astype(float)
    dt_s = t[1] - t[0] if t.size > 1 else np.nan
    k_uni = t.size if t.size < 3 or np.isclose(t[-1] - t[-2], dt_s) else t.size - 1
    for i in range(b):
        ok = np.isfinite(res.y[i]).all(axis=1) & np.isfinite(res.u[i]).all(axis=1)
        k = int(np.flatnonzero(~ok)[0]) if not ok.all() else t.size
        y = res.y[i, :k]
        if res.diverged[i] or not (res.growth_rate[i] < 0) or k < 2:
            out["settling_time"][i] = np.inf
        else:
            ref = y[-1] if tracking else np.zeros(y.shape[1])
            dev = np.abs(y - ref).max(axis=1)
            peak = dev.max()
            above = np.flatnonzero(dev > settling_fraction * peak)
            if above.size and above[-1] >= k - 1:
                out["settling_time"][i] = np.inf          # not settled within the run
            else:
                out["settling_time"][i] = float(t[above[-1] + 1]) if above.size else float(t[0])
        ku = min(k, k_uni)
        if ku >= 4:
            u = res.u[i, :ku]
            u = u - u.mean(axis=0)
            U = np.fft.rfft(u, axis=0)
            f = np.fft.rfftfreq(ku, dt_s)
            w = np.full(f.shape, 2.0)
            w[0] = 1.0
            if ku % 2 == 0:
                w[-1] = 1.0
            sel = f > activity_frequency
            out["control_activity"][i] = float(np.sqrt((w[sel, None] * np.abs(U[sel]) ** 2).sum()
                                                       / ku ** 2))
    return out


def evaluate_transient_batch(task: TransientTask, params: dict) -> dict:
    """Integrate one batch of grid points together and return their metrics.

    ``params``: ``tau`` (float), ``nu``, ``gamma_scale`` (arrays, one entry per point) and
    ``index`` (flat grid indices, passed through).  The worker function of
    :func:`run_transient`; ``nu`` sets ``nu_x = nu_y``.

    Parameters
    ----------
    task : TransientTask
        The resolved run and the metric settings.
    params : dict
        One batch: ``tau`` [s] (float), ``nu`` and ``gamma_scale`` (arrays of length b) and
        ``index`` (flat indices into the ``(tau, gamma_scale, nu)`` grid).

    Returns
    -------
    dict
        The arrays of :func:`transient_metrics` (shape ``(b,)``), ``index`` and ``dt`` [s].

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "scalar_sim",      # Eqs. (19)-(20): x' = x - 3u, y = x
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "simulation": {"defaults": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0],
    ...                                 "t_final": 2.0},
    ...                    "cases": [{"name": "mrac", "nu": 0.0},
    ...                              {"name": "ocm", "nu": 1.0, "tau": 0.01}]}})
    >>> import numpy as np
    >>> run = resolve_cases(cfg)[0].with_(t_final=5.0)
    >>> task = TransientTask(run=run, settling_fraction=0.02, activity_frequency=10.0)
    >>> m = evaluate_transient_batch(task, {"tau": 0.0, "nu": np.array([0.0, 1.0]),
    ...                                     "gamma_scale": np.array([1.0, 1.0]),
    ...                                     "index": np.array([0, 1])})
    >>> m["settling_time"].round(4), m["index"]
    (array([2.9093, 3.0358]), array([0, 1]))
    """
    nu = np.asarray(params["nu"], dtype=float)
    kw = dict(delay=float(params["tau"]), nu_x=nu, nu_y=nu,
              gamma_scale=np.asarray(params["gamma_scale"], dtype=float))
    res = _simulate(task.run, **kw)
    mkw = dict(settling_fraction=task.settling_fraction,
               activity_frequency=task.activity_frequency,
               tracking=task.run.kwargs["command"] is not None)
    m = transient_metrics(res, **mkw)
    m["step_change"] = np.full(nu.size, np.nan)
    dt = res.dt
    if task.check and res.method == "fixed":    # report the half-step run, check against res
        every = int(task.run.kwargs.get("record_every", 1))
        fine = _simulate(task.run, dt=res.dt / 2, record_every=2 * every, **kw)
        coarse, m = m, transient_metrics(fine, **mkw)
        m["step_change"] = _point_changes(m, coarse)
        dt = fine.dt
    m["index"] = np.asarray(params["index"])
    m["dt"] = dt
    return m


#: Transient metrics compared under step refinement, with the floor of their relative change.
TRANSIENT_FLOORS = (("peak_abs_u", 1e-12), ("peak_abs_y", 1e-12), ("final_gain_norm", 1e-12),
                    ("growth_rate", 0.01), ("settling_time", 1e-12),
                    ("control_activity", 1e-12))


def _point_changes(a: dict, b: dict, floors=TRANSIENT_FLOORS, verdicts=("diverged",),
                   changes: Optional[dict] = None) -> np.ndarray:
    """Per-point largest relative change between the metrics of a batch and its half-step
    rerun: ``floors`` are ``(metric, floor of the denominator)`` pairs (rates relative to at
    least 0.01 1/s); points diverged in both runs: the verdicts only; a flip of any of the
    ``verdicts`` (boolean per point): inf.  ``changes``, when given, receives the per-point
    change of each metric and verdict (0 or inf) by name."""
    both = (np.asarray(a["diverged"]) > 0) & (np.asarray(b["diverged"]) > 0)
    out = np.zeros(both.shape)
    changes = {} if changes is None else changes
    with np.errstate(all="ignore"):
        for k, floor in floors:
            x, y = a[k], b[k]
            ch = np.abs(y - x) / np.maximum(np.maximum(np.abs(x), np.abs(y)), floor)
            ch = np.where(x == y, 0.0, ch)                      # equal (also inf = inf)
            ch = np.where(np.isfinite(x) != np.isfinite(y), np.inf, ch)
            changes[k] = np.where(both, 0.0, np.nan_to_num(ch, nan=0.0, posinf=np.inf))
    for v in verdicts:
        changes[v] = np.where(np.asarray(a[v], dtype=bool) != np.asarray(b[v], dtype=bool),
                              np.inf, 0.0)
    for ch in changes.values():
        out = np.maximum(out, ch)
    return out


def _axis_values(spec) -> np.ndarray:
    return spec.values() if isinstance(spec, RangeAxisSpec) else np.asarray(spec, dtype=float)


def transient_batches(cfg: Config, run: ResolvedRun, tr: TransientSpec):
    """Grid axes and the batches (one τ each, points sorted by Γ scale) of a transient grid."""
    taus, gs, nus = (_axis_values(tr.tau), _axis_values(tr.gamma_scale), _axis_values(tr.nu))
    # step probe at the largest Γ scale: stop after one step (threshold 0) to learn dt
    probe = _simulate(run, nu_x=float(nus.max()), nu_y=float(nus.max()),
                      gamma_scale=float(gs.max()), delay=float(taus.max()),
                      divergence_threshold=1e-300)
    dt = probe.dt
    rec = run.kwargs["record_every"]
    nyq = 0.5 / (dt * rec)
    if not tr.activity_frequency < nyq:
        raise ConfigError(f"must be below the Nyquist frequency of the stored samples, "
                          f"{nyq:.4g} Hz (step {dt:.3g} s x record_every {rec})",
                          key="transient.activity_frequency")
    n_rec = int(math.ceil(run.kwargs["t_final"] / dt / rec)) + 2
    mdl = run.design.model
    N = run.plant.n_states + 2 * mdl.n_states
    per_sample = 8 * (4 * N + 3 * mdl.n_inputs * (mdl.n_states + mdl.n_outputs)
                      + 3 * mdl.n_outputs + 4 * mdl.n_inputs) * 2
    cap = max(1, int(tr.memory_mb * 2 ** 20 // (per_sample * n_rec)))
    size = max(1, min(tr.max_batch, cap))
    G, NU = np.meshgrid(gs, nus, indexing="ij")
    flat_g, flat_nu = G.ravel(), NU.ravel()
    order = np.lexsort((flat_nu, flat_g))
    batches = []
    for i_t, tau in enumerate(taus):
        for start in range(0, order.size, size):
            sel = order[start:start + size]
            batches.append({"tau": float(tau), "nu": flat_nu[sel], "gamma_scale": flat_g[sel],
                            "index": i_t * order.size + sel})
    return taus, gs, nus, batches


def count_transient_batches(cfg: Config, *, base_dir=None) -> int:
    """Number of simulation batches (resumable items) of the config's ``transient`` grid."""
    tr = cfg.transient
    if tr is None:
        raise ConfigError("the config has no 'transient' section", key="transient")
    merged = merge_runs(cfg.simulation.defaults if cfg.simulation else None, tr.run)
    run = resolve_run(cfg, merged, name="transient", key="transient.run", base_dir=base_dir)
    return len(transient_batches(cfg, run, tr)[3])


def run_transient(cfg: Config, *, base_dir=None, jobs: int = JOBS,
                  backend: Optional[Backend] = None,
                  chunk_size: Optional[int] = 1, completed: Optional[dict] = None,
                  on_chunk: Optional[Callable[[int, list], None]] = None,
                  progress: Optional[Callable[[int, int], None]] = None,
                  check: bool = True) -> TransientResult:
    """Transient metrics over the config's ``transient`` grid, batched and in parallel.

    Items are the simulation batches; ``backend``, ``chunk_size`` (batches per chunk),
    ``completed`` and ``on_chunk`` as :func:`ocmsweep.sweeps.engine.run_chunks` (resumable
    sweeps).  The run is ``simulation.defaults`` merged with ``transient.run``; ``nu`` sets
    ``nu_x = nu_y`` and ``gamma_scale`` multiplies both Γ.  A batch holds grid points of one
    τ (at most ``transient.max_batch``, fewer when ``transient.memory_mb`` would be exceeded)
    integrated together by one :func:`ocmsweep.core.simulate.simulate` call; metrics by
    :func:`transient_metrics`.

    Parameters
    ----------
    cfg : Config
        A validated config with a ``transient`` section.
    base_dir : str or Path, optional
        Folder of the config, for relative command files.
    jobs : int
        Local worker processes when ``backend`` is not given (>= 1).
    backend : Backend, optional
        Where the batches run (default: loky with ``jobs`` processes).
    chunk_size : int, optional
        Batches per chunk (default 1).
    completed : dict, optional
        ``{chunk_id: [batch metrics, ...]}`` already computed (resume).
    on_chunk : callable, optional
        ``on_chunk(chunk_id, results)`` as each chunk arrives.
    progress : callable, optional
        ``progress(done, total)`` in batches.
    check : bool
        Run every batch also at half its step and report that run;
        ``metrics["step_change"]`` is each point's largest relative change against the
        full-step run (docs/simulation.md).

    Returns
    -------
    TransientResult
        ``metrics[name]`` of shape ``(n_tau, n_gamma_scale, n_nu)``.

    Raises
    ------
    ConfigError
        ``transient`` when the section is missing, ``--jobs`` < 1,
        ``transient.activity_frequency`` not below the Nyquist frequency of the stored
        samples, or any error of :func:`resolve_run` (keys below ``transient.run``).

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "toy_transient",
    ...     "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
    ...     "transient": {"run": {"gamma_x": 10.0, "gamma_y": 10.0, "x0": [1.0], "t_final": 5.0},
    ...                   "nu": [0.0, 1.0], "gamma_scale": [1.0], "tau": [0.0, 0.1]}})
    >>> tr = run_transient(cfg, jobs=1)
    >>> tr.n_batches, tr.metrics["peak_abs_u"].shape        # (tau, gamma_scale, nu)
    (2, (2, 1, 2))
    >>> tr.metrics["settling_time"][0].round(4)              # tau = 0: as transient_metrics
    array([[2.9093, 3.0358]])
    """
    tr = cfg.transient
    if tr is None:
        raise ConfigError("the config has no 'transient' section", key="transient")
    if jobs < 1:
        raise ConfigError(f"must be >= 1, got {jobs}", key="--jobs")
    merged = merge_runs(cfg.simulation.defaults if cfg.simulation else None, tr.run)
    run = resolve_run(cfg, merged, name="transient", key="transient.run", base_dir=base_dir)
    taus, gs, nus, batches = transient_batches(cfg, run, tr)
    task = TransientTask(run=run, settling_fraction=tr.settling_fraction,
                         activity_frequency=tr.activity_frequency, check=bool(check))
    backend = backend or Backend("loky", jobs=jobs)
    shape = (taus.size, gs.size, nus.size)
    metrics = {k: np.full(int(np.prod(shape)), np.nan) for k in TRANSIENT_METRICS}
    outs = run_chunks(evaluate_transient_batch, task, batches, backend=backend,
                      chunk_size=chunk_size, completed=completed, on_chunk=on_chunk,
                      progress=progress)
    for m in outs:                     # one dict of metric arrays per simulation batch
        for k in TRANSIENT_METRICS:
            metrics[k][m["index"]] = m[k]
    metrics = {k: v.reshape(shape) for k, v in metrics.items()}
    return TransientResult(name=cfg.name, config_yaml=config_to_yaml(cfg), tau=taus,
                           gamma_scale=gs, nu=nus, metrics=metrics,
                           settling_fraction=tr.settling_fraction,
                           activity_frequency=tr.activity_frequency, n_batches=len(batches),
                           params=run.params)


def finite_or_none(v):
    """A JSON-ready number: ``None`` for ``None``, NaN and ±inf, else a ``float``.

    Parameters
    ----------
    v : float or None
        The value.

    Returns
    -------
    float or None

    Examples
    --------
    >>> finite_or_none(float("inf")), finite_or_none(2)
    (None, 2.0)
    """
    if v is None:
        return None
    v = float(v)
    return None if not math.isfinite(v) else v
