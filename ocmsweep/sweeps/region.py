"""Sweep orchestration: config → scenarios → parallel evaluation → result arrays.

A *scenario* is one point of the extra axes (``delta_A``, ``delta_B``, ``delta_C``,
``delta_D``, ``rho``); each scenario gets its own LQG/OCM design, exact stable
s-intervals and a spectral-abscissa map over the ``(nu_x, nu_y)`` grid.  Scenarios are
evaluated by :func:`evaluate_region_scenario`, a pure function of an explicit
:class:`RegionTask` (no global state), so they run unchanged in joblib worker processes.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from threadpoolctl import threadpool_limits

from ..defaults import JOBS
from ..config.spec import (PERTURBATION_AXES, Config, ResolvedAxis, config_to_yaml, resolve_axes,
                     resolve_matrix, resolve_named_models)
from ..errors import ConfigError, OcmSweepError
from ..models.linear_model import LinearModel, perturb
from ..core.lyapunov import lyapunov_bounds
from ..core.norms import default_sigma, mismatch_norm, spectral_abscissa_of_models
from ..core.ocm import asymptotic_closed_loop, design_ocm, s_from_nu
from .engine import Backend, run_chunks
from ..core.stability import (boundary_curve, in_intervals, nu_critical, nu_diagonal_intervals,
                              spectral_abscissa, stable_s_intervals)

__all__ = [
    "DesignWeights",
    "RegionTask",
    "LyapunovReading",
    "LyapunovSummary",
    "ScenarioResult",
    "RegionResult",
    "validate_region",
    "build_region_task",
    "scenario_grid",
    "scenario_perturbation",
    "evaluate_region_scenario",
    "run_region",
]


@dataclass(frozen=True)
class DesignWeights:
    """Resolved design matrices (Section II; Eq. 31 for ``rho``; Eq. 50 for ``G_x``)."""

    Q_lqr: np.ndarray
    R_lqr: np.ndarray
    Q_est: np.ndarray
    R_est: np.ndarray
    Q_lyap: np.ndarray
    rho: Optional[float]
    G_x: Optional[np.ndarray]
    adapt_y: bool
    A_ref: Optional[np.ndarray] = None


@dataclass(frozen=True)
class RegionTask:
    """Everything one scenario evaluation needs, passed explicitly to workers.

    ``grid_abscissa=False`` skips the spectral-abscissa map (the stable mask, intervals and
    boundaries come from the exact method anyway); ``abscissa_method`` is passed to
    :func:`ocmsweep.core.stability.spectral_abscissa_of_s` (``"eig"``: LAPACK at every point,
    the path before the modal continuation existed; kept as the benchmark baseline).
    ``designs`` holds ``(rho, OcmDesign)`` pairs computed ahead of the scenarios (the design
    depends on the model, the weights and ``rho`` only, not on the plant perturbation):
    :func:`run_region` fills it when every scenario has the same ``rho``; a scenario whose
    ``rho`` is not there designs its own.
    """

    model: LinearModel
    plant_base: LinearModel
    perturbation: dict
    weights: DesignWeights
    nu_x: np.ndarray
    nu_y: Optional[np.ndarray]
    sigma: float
    lyapunov_R: np.ndarray
    lyapunov_ideal: str
    grid_abscissa: bool = True
    abscissa_method: str = "auto"
    designs: tuple = ()


@dataclass(frozen=True)
class LyapunovReading:
    """One reading of the Eq. (14) bound on a scenario.

    Attributes
    ----------
    feasible : bool
        Whether the reading certifies any ``nu``.
    nu_x_range, nu_y_range : tuple of float or None
        Certified ``(lower, upper)`` ranges (``upper`` may be ``inf``); None when infeasible.
    reason : str
        Which inequality fails, or why the range is what it is.
    """

    feasible: bool
    nu_x_range: Optional[tuple]
    nu_y_range: Optional[tuple]
    reason: str


@dataclass(frozen=True)
class LyapunovSummary:
    """The Lyapunov bounds (Eqs. 8-14) of one scenario, as stored and written.

    Attributes
    ----------
    c : dict of str to float
        The constants ``c1`` … ``c12`` and cross terms (Eq. 11), by name.
    assumptions_hold : bool
        Whether the bound's assumptions hold for this plant/model pair.
    notes : tuple of str
        Remarks of the derivation (docs/lyapunov_bounds.md).
    corrected, literal : LyapunovReading
        The corrected reading of Eq. (14) and the literal (as printed) one.
    """

    c: dict
    assumptions_hold: bool
    notes: tuple
    corrected: LyapunovReading
    literal: LyapunovReading

    def reading(self, name: str) -> LyapunovReading:
        """The ``"corrected"`` or ``"literal"`` reading.

        Parameters
        ----------
        name : {"corrected", "literal"}
            Which reading.

        Returns
        -------
        LyapunovReading
        """
        return {"corrected": self.corrected, "literal": self.literal}[name]


@dataclass(frozen=True)
class ScenarioResult:
    """Result of one scenario.

    Attributes
    ----------
    params : dict
        Values of the extra axes (``rho`` ``inf`` means no LTR).
    spectral_abscissa : ndarray, shape (n_nu_x, n_nu_y) or (n_nu_x,) without K_y
        Largest real part of the eigenvalues of A_cl∞ (Eq. 18) [1/s]; None when the task
        skipped it (``grid_abscissa=False``).
    s_stable : ndarray, shape (k, 2)
        Exact stable intervals of ``s = 1/nu_x + 1/nu_y``.
    s_boundaries : ndarray
        ``s`` where stability changes.
    nu_diagonal_stable : ndarray, shape (k, 2)
        Stable intervals of ``nu`` on ``nu_x = nu_y`` (or of ``nu_x`` without ``K_y``).
    nu_critical : ndarray
        Diagonal ``nu`` at the boundaries.
    observer_gain_norm : float
        ``||L||_2``.
    baseline_stable : bool
        Whether the non-adaptive LQG loop (``s = 0``) is stable.
    L, K_lqr : ndarray
        Observer and LQR gains of this scenario's design.
    model_difference_norm : float
        ``||G_p - G_c||_σ-2`` (Eq. 30) at the sweep's common ``σ`` (``inf`` when D differs).
    lyapunov : LyapunovSummary or None
        Lyapunov bounds (Eqs. 8-14): ``c`` (c1…c12), the ``corrected`` and ``literal``
        readings (``feasible``, ``nu_x_range``, ``nu_y_range``, ``reason``) and
        ``assumptions_hold``. None when the plant has more states than the model (the bound needs n_p = n_c).
    boundary_nu_y : ndarray, shape (n_boundaries, n_nu_x)
        Exact boundary curves ``1/nu_x + 1/nu_y = s_b`` sampled at the ``nu_x`` axis
        (NaN where the curve does not exist); empty without ``K_y``.
    stable : ndarray of bool, same shape as ``spectral_abscissa``
        Stable grid points from the exact intervals (``s`` inside ``s_stable``) and a
        Hurwitz ``A_ref``; None only in results pickled before this field existed.
    """

    params: dict
    spectral_abscissa: np.ndarray
    s_stable: np.ndarray
    s_boundaries: np.ndarray
    nu_diagonal_stable: np.ndarray
    nu_critical: np.ndarray
    observer_gain_norm: float
    baseline_stable: bool
    L: np.ndarray
    K_lqr: np.ndarray
    boundary_nu_y: np.ndarray
    model_difference_norm: float
    lyapunov: Optional[LyapunovSummary]
    n_missed: int = 0
    stable: Optional[np.ndarray] = None

    @property
    def max_stable_nu(self) -> float:
        """Supremum of the stable diagonal ``nu`` (``inf`` if unbounded, NaN if none)."""
        iv = self.nu_diagonal_stable
        return float(iv[:, 1].max()) if iv.size else float("nan")


@dataclass(frozen=True)
class RegionResult:
    """A whole region sweep: scenarios in C order over ``extra_axes``."""

    name: str
    config_yaml: str
    extra_axes: list
    nu_x: ResolvedAxis
    nu_y: Optional[ResolvedAxis]
    adapt_y: bool
    sigma: float
    scenarios: list = field(repr=False)
    #: Names of the controller model's ``states``, ``inputs`` and ``outputs``
    #: (:meth:`~ocmsweep.models.linear_model.LinearModel.signal_names`); None: not known.
    signal_names: Optional[dict] = field(default=None, repr=False)

    @property
    def shape(self) -> tuple:
        return tuple(a.values.size for a in self.extra_axes)

    def stacked(self, attr: str) -> np.ndarray:
        """Stack a per-scenario array attribute into shape ``extra_shape + item_shape``.

        Parameters
        ----------
        attr : str
            Name of a :class:`ScenarioResult` field whose value has the same shape in every
            scenario (e.g. ``"stable"``, ``"spectral_abscissa"``, ``"K_lqr"``, or
            ``"nu_critical"`` when every scenario has the same number of boundaries).

        Returns
        -------
        numpy.ndarray
            Shape ``self.shape + item_shape`` (scenarios in C order over ``extra_axes``).

        Raises
        ------
        ValueError
            When the per-scenario arrays differ in shape (from :func:`numpy.stack`).

        Examples
        --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "two_state",       # Eq. (29), Fig. 5 perturbation
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "plant": {"perturbation": {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}},
    ...     "sweep": {"nu_x": [1.0, 1.5], "nu_y": [1.0, 1.5], "delta_A": [0.0, 0.05]}})
        >>> r = run_region(cfg, jobs=1)
        >>> r.shape
        (2,)
        >>> r.stacked("stable")            # (delta_A, nu_x, nu_y)
        array([[[ True,  True],
                [ True,  True]],
        <BLANKLINE>
               [[ True, False],
                [False, False]]])
        """
        items = [np.asarray(getattr(s, attr)) for s in self.scenarios]
        return np.stack(items).reshape(self.shape + items[0].shape)

    @property
    def spectral_abscissa(self) -> Optional[np.ndarray]:
        """Stacked abscissa maps; None when the sweep skipped them."""
        if any(s.spectral_abscissa is None for s in self.scenarios):
            return None
        return self.stacked("spectral_abscissa")

    @property
    def stable(self) -> np.ndarray:
        """Stable grid points from the exact intervals (Eq. 18 loop Hurwitz)."""
        if all(s.stable is not None for s in self.scenarios):
            return self.stacked("stable")
        return self.spectral_abscissa < 0


def build_region_task(cfg: Config) -> tuple[RegionTask, list[ResolvedAxis], ResolvedAxis,
                                           Optional[ResolvedAxis]]:
    """Resolve a validated config into a :class:`RegionTask` and its axes.

    Builds model and plant base (:func:`~ocmsweep.config.spec.resolve_named_models`), the
    design weights (matrix shorthands, ``G_x`` of Eq. (50) from ``design.adapt_mask``), the
    axes (:func:`~ocmsweep.config.spec.resolve_axes`) and one common ``σ`` for the
    model-difference norm of Eq. (30) over every scenario's plant (``norm.sigma``, or
    ``max(0, α) + norm.margin`` with α the largest real part of all models' eigenvalues).
    No design is computed here (see :func:`validate_region`).

    Parameters
    ----------
    cfg : Config
        A validated config.

    Returns
    -------
    task : RegionTask
        Everything a scenario evaluation needs (``designs`` still empty).
    extra_axes : list of ResolvedAxis
        The scenario axes (``delta_*``, ``rho``) in canonical order.
    nu_x_axis : ResolvedAxis
    nu_y_axis : ResolvedAxis or None
        ``None`` without ``K_y`` adaptation (or with ``sweep.diagonal``).

    Raises
    ------
    ConfigError
        For bad models, matrices or axes (see :func:`~ocmsweep.config.spec.resolve_axes`),
        ``design.adapt_mask`` with the wrong number of entries, or a ``norm.sigma`` not above
        ``max(0, α)``.

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "two_state",       # Eq. (29), Fig. 5 perturbation
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "plant": {"perturbation": {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}},
    ...     "sweep": {"nu_x": [1.0, 1.5], "nu_y": [1.0, 1.5], "delta_A": [0.0, 0.05]}})
    >>> task, extra, nu_x, nu_y = build_region_task(cfg)
    >>> [a.name for a in extra], nu_x.values
    (['delta_A'], array([1. , 1.5]))
    >>> task.perturbation
    {'delta_A': 0.05, 'delta_B': -0.05, 'delta_C': -0.05, 'delta_D': 0.0}
    """
    named_model, named_plant = resolve_named_models(cfg)
    model, plant_base = named_model.model, named_plant.model
    n, m, p = model.n_states, model.n_inputs, model.n_outputs
    d = cfg.design
    G_x = None
    if d.adapt_mask is not None:
        if any(isinstance(x, str) for x in d.adapt_mask):
            # imported here: the scenario workers never need the model-file readers (h5py,
            # scipy.io), which would add to every worker's start-up
            from ..models.sources import names_to_mask
            G_x = np.diag(names_to_mask(named_model, d.adapt_mask, key="design.adapt_mask"))
        elif len(d.adapt_mask) != n:
            raise ConfigError(f"needs {n} entries (one per model state), got {len(d.adapt_mask)}",
                              key="design.adapt_mask")
        else:
            G_x = np.diag(np.array(d.adapt_mask, dtype=float))
    weights = DesignWeights(
        Q_lqr=resolve_matrix(d.lqr.Q, (n, n), "design.lqr.Q"),
        R_lqr=resolve_matrix(d.lqr.R, (m, m), "design.lqr.R"),
        Q_est=resolve_matrix(d.kalman.Q, (n, n), "design.kalman.Q"),
        R_est=resolve_matrix(d.kalman.R, (p, p), "design.kalman.R"),
        Q_lyap=resolve_matrix(d.lyapunov_Q, (n, n), "design.lyapunov_Q"),
        rho=d.kalman.rho, G_x=G_x, adapt_y=d.adapt_y,
        A_ref=None if d.reference_A is None else resolve_matrix(d.reference_A, (n, n),
                                                                  "design.reference_A"))
    extra, nu_x, nu_y = resolve_axes(cfg)
    perturbation = cfg.plant.perturbation.model_dump()
    plants = [perturb(plant_base, **scenario_perturbation(perturbation, p))
              for p in scenario_grid(extra)]
    sigma = _common_sigma(cfg, model, plants)
    task = RegionTask(model=model, plant_base=plant_base, perturbation=perturbation,
                      weights=weights, nu_x=nu_x.values,
                      nu_y=None if nu_y is None else nu_y.values, sigma=sigma,
                      lyapunov_R=resolve_matrix(cfg.lyapunov.R, (n, n), "lyapunov.R"),
                      lyapunov_ideal=cfg.lyapunov.ideal)
    return task, extra, nu_x, nu_y


def scenario_grid(extra_axes: list[ResolvedAxis]) -> list[dict]:
    """All combinations of the extra axes, in C order (last axis fastest).

    Parameters
    ----------
    extra_axes : list of ResolvedAxis
        The scenario axes (as from :func:`~ocmsweep.config.spec.resolve_axes`).

    Returns
    -------
    list of dict
        One ``{axis name: float value}`` per scenario; ``[{}]`` (one scenario without
        parameters) when there are no extra axes.

    Examples
    --------
    >>> import numpy as np
    >>> from ocmsweep.config.spec import ResolvedAxis
    >>> dA = ResolvedAxis("delta_A", np.array([0.0, 0.05]), "1", "")
    >>> rho = ResolvedAxis("rho", np.array([np.inf, 1.0]), "1", "")
    >>> scenario_grid([dA, rho])
    [{'delta_A': 0.0, 'rho': inf}, {'delta_A': 0.0, 'rho': 1.0}, {'delta_A': 0.05, 'rho': inf}, {'delta_A': 0.05, 'rho': 1.0}]
    >>> scenario_grid([])
    [{}]
    """
    names = [a.name for a in extra_axes]
    return [dict(zip(names, map(float, combo)))
            for combo in itertools.product(*(a.values for a in extra_axes))]


def evaluate_region_scenario(task: RegionTask, params: dict) -> ScenarioResult:
    """Design, exact s-intervals and (nu_x, nu_y) spectral-abscissa map for one scenario.

    The scenario's plant is ``task.plant_base`` with ``task.perturbation`` updated by the
    scenario's ``delta_*`` values; its LTR ``rho`` (Eq. 31) is the scenario's ``rho`` (``inf``:
    none) or the design's.  The OCM design (from ``task.designs`` when computed ahead) gives
    ``A_cl∞`` of Eq. (18); the exact stable intervals of ``s = 1/nu_x + 1/nu_y`` decide the
    ``stable`` mask on the grid (together with a Hurwitz ``A_ref``), and the
    spectral-abscissa map is computed when ``task.grid_abscissa``.  Also the model
    difference norm (Eq. 30) and the Lyapunov bounds (Eqs. 8-14, when n_p = n_c).  A pure
    function of its arguments (the worker function of :func:`run_region`).

    Parameters
    ----------
    task : RegionTask
        The resolved sweep (:func:`build_region_task`).
    params : dict
        The scenario's axis values (one entry of :func:`scenario_grid`).

    Returns
    -------
    ScenarioResult

    Raises
    ------
    OcmSweepError
        When the design fails (e.g. :class:`~ocmsweep.errors.DesignError`); the message
        names the scenario's parameters.

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "two_state",       # Eq. (29), Fig. 5 perturbation
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "plant": {"perturbation": {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}},
    ...     "sweep": {"nu_x": [1.0, 1.5], "nu_y": [1.0, 1.5], "delta_A": [0.0, 0.05]}})
    >>> task, extra, nu_x, nu_y = build_region_task(cfg)
    >>> res = evaluate_region_scenario(task, {"delta_A": 0.05})
    >>> res.nu_critical                  # the paper's 1.175 (Figs. 5, 6b)
    array([1.17674338])
    >>> res.stable                       # (nu_x, nu_y) in {1, 1.5}^2
    array([[ True, False],
           [False, False]])
    """
    try:
        return _evaluate(task, params)
    except OcmSweepError as exc:
        if params:
            where = ", ".join(f"{k}={_fmt(v)}" for k, v in params.items())
            raise type(exc)(f"{exc.message} (scenario {where})", key=exc.key) from None
        raise


def run_region(cfg: Config, *, jobs: int = JOBS, backend: Optional[Backend] = None,
               chunk_size: Optional[int] = None, completed: Optional[dict] = None,
               on_chunk: Optional[Callable[[int, list], None]] = None,
               progress: Optional[Callable[[int, int], None]] = None,
               grid_abscissa: bool = True, abscissa_method: str = "auto",
               config_yaml: Optional[str] = None) -> RegionResult:
    """Evaluate every scenario of a region config, chunk by chunk, on a backend.

    Parameters
    ----------
    cfg : Config
        Validated configuration.
    jobs : int
        Local worker processes when ``backend`` is not given (1 runs in this process).
    backend : Backend, optional
        Where to run (default: loky with ``jobs`` processes).
    chunk_size : int, optional
        Scenarios per chunk (default: about four chunks per worker).
    completed : dict, optional
        ``{chunk_id: [ScenarioResult, ...]}`` already computed (resume); not recomputed.
    on_chunk : callable, optional
        Called as ``on_chunk(chunk_id, results)`` in this process as each chunk arrives.
    progress : callable, optional
        Called as ``progress(done, total)`` (scenarios) after each chunk.
    grid_abscissa : bool
        Compute the spectral-abscissa map over the ``(nu_x, nu_y)`` grid (the HDF5
        ``spectral_abscissa`` dataset).  ``False`` keeps only what the exact method gives
        (intervals, boundaries, the ``stable`` mask), which is all a large model needs when
        only the stable region is wanted.
    abscissa_method : str
        See :func:`ocmsweep.core.stability.spectral_abscissa_of_s` (``"eig"``: LAPACK at
        every point, the reference path).
    config_yaml : str, optional
        ``config_to_yaml(cfg)`` when the caller already has it (the config is serialised
        once per run, never per scenario or chunk).

    Notes
    -----
    Each scenario is a pure function of the task and its parameters, evaluated with BLAS
    limited to one thread, so results are bit-identical whatever the backend, the number of
    jobs or the chunking.

    Examples
    --------
    >>> from ocmsweep.config.spec import load_config          # doctest: +SKIP
    >>> r = run_region(load_config("configs/two_state.yaml"), jobs=1)   # doctest: +SKIP
    >>> r.scenarios[0].nu_critical                            # doctest: +SKIP
    array([1.17674...])
    """
    backend = backend or Backend("loky", jobs=jobs)
    task, extra, nu_x_axis, nu_y_axis = build_region_task(cfg)
    task = dataclasses.replace(task, grid_abscissa=grid_abscissa, abscissa_method=abscissa_method)
    scenarios = scenario_grid(extra)
    rhos = {_scenario_rho(task, p) for p in scenarios}
    if len(rhos) == 1:
        # One design serves every scenario: computed once here (this also fails fast, before
        # any worker starts) instead of once per scenario, with BLAS on one thread as in the
        # workers, so the results are those of a per-scenario design bit for bit.
        with threadpool_limits(limits=1):
            design = _check_design(task, scenarios[0])
        task = dataclasses.replace(task, designs=((rhos.pop(), design),))
    elif not (backend.kind == "loky" and backend.jobs == 1):
        _check_design(task, scenarios[0])  # fail fast, before any worker starts
    # (in-process, the first evaluation raises the same error just as early)
    results = run_chunks(evaluate_region_scenario, task, scenarios, backend=backend,
                         chunk_size=chunk_size, completed=completed, on_chunk=on_chunk,
                         progress=progress)
    if config_yaml is None:
        config_yaml = config_to_yaml(cfg)
    return RegionResult(name=cfg.name, config_yaml=config_yaml, extra_axes=extra,
                        nu_x=nu_x_axis, nu_y=nu_y_axis, adapt_y=cfg.design.adapt_y,
                        sigma=task.sigma, scenarios=results,
                        signal_names={k: task.model.signal_names(k)
                                      for k in ("states", "inputs", "outputs")})


def validate_region(cfg: Config) -> RegionTask:
    """Resolve the config and check the first scenario's design (raises on bad input).

    The region workflow calls it before any output is created, to fail fast: the whole
    config is resolved (:func:`build_region_task`) and the OCM design of the first scenario is
    computed; no sweep is run.

    Parameters
    ----------
    cfg : Config
        A validated config.

    Returns
    -------
    RegionTask
        The resolved task (``designs`` empty).

    Raises
    ------
    ConfigError
        For anything :func:`build_region_task` refuses.
    OcmSweepError
        When the first scenario's design fails (message names the scenario).

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "two_state",       # Eq. (29), Fig. 5 perturbation
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "plant": {"perturbation": {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}},
    ...     "sweep": {"nu_x": [1.0, 1.5], "nu_y": [1.0, 1.5], "delta_A": [0.0, 0.05]}})
    >>> type(validate_region(cfg)).__name__
    'RegionTask'
    >>> bad = parse_config({"name": "x", "design": {"adapt_mask": [1]},
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]}})
    >>> validate_region(bad)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: design.adapt_mask: needs 2 entries (one per model state), got 1
    """
    task, extra, _, _ = build_region_task(cfg)
    _check_design(task, scenario_grid(extra)[0])
    return task


def _check_design(task, params):
    """The design of scenario ``params``; its errors name the scenario."""
    try:
        return _design(task, _scenario_rho(task, params))
    except OcmSweepError as exc:
        if params:
            where = ", ".join(f"{k}={_fmt(v)}" for k, v in params.items())
            raise type(exc)(f"{exc.message} (scenario {where})", key=exc.key) from None
        raise


def _scenario_rho(task, params):
    """The LTR ``rho`` of a scenario (Eq. 31); None means no LTR."""
    rho = params.get("rho", task.weights.rho)
    return None if rho is None or np.isinf(rho) else rho


def _design(task, rho):
    """The design for ``rho``: from ``task.designs`` when computed ahead, else computed."""
    for key, design in task.designs:
        if key == rho:
            return design
    w = task.weights
    return design_ocm(task.model, Q_lqr=w.Q_lqr, R_lqr=w.R_lqr, Q_est=w.Q_est, R_est=w.R_est,
                      Q_lyap=w.Q_lyap, rho=rho, G_x=w.G_x, A_ref=w.A_ref)


def _evaluate(task: RegionTask, params: dict) -> ScenarioResult:
    w = task.weights
    pert = scenario_perturbation(task.perturbation, params)
    design = _design(task, _scenario_rho(task, params))
    plant = perturb(task.plant_base, **pert)
    cl = asymptotic_closed_loop(design, plant)
    if task.nu_y is None:
        s_grid = s_from_nu(task.nu_x, task.nu_x, adapt_y=w.adapt_y)
    else:
        s_grid = s_from_nu(task.nu_x[:, None], task.nu_y[None, :])
    # The grid's abscissa is evaluated together with the exact method's test points.
    si = stable_s_intervals(cl.F_0, cl.U, cl.Vt, abscissa_method=task.abscissa_method,
                            abscissa_at=s_grid if task.grid_abscissa else None)
    alpha_ref = float(spectral_abscissa(design.A_ref))
    stable = in_intervals(s_grid, si.intervals) & (alpha_ref < 0)
    alpha = None
    if task.grid_abscissa:
        alpha = np.maximum(si.abscissa_at, alpha_ref)
    return ScenarioResult(
        params=dict(params), spectral_abscissa=alpha, stable=stable, s_stable=si.intervals,
        s_boundaries=si.boundaries,
        nu_diagonal_stable=nu_diagonal_intervals(si.intervals, adapt_y=w.adapt_y),
        nu_critical=nu_critical(si.boundaries, adapt_y=w.adapt_y),
        observer_gain_norm=design.observer_gain_norm, baseline_stable=si.stable_at_zero,
        L=design.L, K_lqr=design.K_lqr,
        boundary_nu_y=(np.array([boundary_curve(b, task.nu_x) for b in si.boundaries])
                       .reshape(si.boundaries.size, task.nu_x.size) if task.nu_y is not None
                       else np.empty((0, task.nu_x.size))),
        model_difference_norm=mismatch_norm(plant, task.model, sigma=task.sigma).value,
        lyapunov=_lyapunov_summary(design, plant, task),
        n_missed=si.n_missed)


def scenario_perturbation(base: dict, params: dict) -> dict:
    """The plant perturbation of one scenario: ``base`` with its ``delta_*`` axes applied.

    Parameters
    ----------
    base : dict
        ``plant.perturbation`` (``delta_A`` … ``delta_D``).
    params : dict
        The scenario's axis values (``rho`` and other keys are ignored).

    Returns
    -------
    dict

    Examples
    --------
    >>> scenario_perturbation({"delta_A": 0.05, "delta_B": 0.0}, {"delta_B": -0.1, "rho": 1.0})
    {'delta_A': 0.05, 'delta_B': -0.1}
    """
    pert = dict(base)
    pert.update({k: v for k, v in params.items() if k in PERTURBATION_AXES})
    return pert


def _common_sigma(cfg: Config, model: LinearModel, plants: list) -> float:
    """One σ for the whole sweep so the norms are comparable (Eq. 30)."""
    alpha = spectral_abscissa_of_models(model, *plants)
    if cfg.norm.sigma is None:
        return default_sigma(model, *plants, margin=cfg.norm.margin)
    if not (np.isfinite(cfg.norm.sigma) and cfg.norm.sigma > max(alpha, 0.0)):
        raise ConfigError(f"must be > 0 and above the largest real part of the models' "
                          f"eigenvalues ({alpha:.6g}), got {cfg.norm.sigma:g}", key="norm.sigma")
    return float(cfg.norm.sigma)


def _lyapunov_summary(design, plant, task) -> Optional[LyapunovSummary]:
    if plant.n_states != task.model.n_states:
        return None
    try:
        b = lyapunov_bounds(design, plant, R=task.lyapunov_R, ideal=task.lyapunov_ideal)
    except OcmSweepError as exc:
        raise exc.with_key("lyapunov") from None

    def reading(name):
        r = b.reading(name)
        return LyapunovReading(
            feasible=bool(r.feasible),
            nu_x_range=None if r.nu_x_range is None else tuple(map(float, r.nu_x_range)),
            nu_y_range=None if r.nu_y_range is None else tuple(map(float, r.nu_y_range)),
            reason=r.reason)

    c = {**{k: float(v) for k, v in b.c.items()}, **{k: float(v) for k, v in b.c_cross.items()}}
    return LyapunovSummary(c=c, assumptions_hold=bool(b.assumptions_hold), notes=tuple(b.notes),
                           corrected=reading("corrected"), literal=reading("literal"))


def _fmt(v):
    return "none" if np.isinf(v) else f"{v:g}"
