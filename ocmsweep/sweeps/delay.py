"""Delay-margin sweeps: t_d and ω over ν (and the scenario axes), on the sweep engine.

Each scenario (a point of the ``delta_*``/``rho`` axes) gets its own design; the delay margin
of the asymptotic loop (Eq. 22) is then computed at every ν point by
:func:`ocmsweep.core.delay.delay_margin_curve`.  Workers receive an explicit :class:`DelayTask`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from ..defaults import JOBS
from ..config.spec import Config, ResolvedAxis, config_to_yaml
from ..core.delay import delay_margin_curve
from ..errors import ConfigError, OcmSweepError
from ..models.linear_model import perturb
from ..core.ocm import design_ocm
from .engine import Backend, run_chunks
from .region import RegionTask, build_region_task, scenario_grid, scenario_perturbation

__all__ = ["DelayTask", "DelayScenarioResult", "DelayResult", "STATUS_CODES", "run_delay"]

STATUS_CODES = {"finite": 0, "unstable_at_zero": 1, "delay_independent": 2}


@dataclass(frozen=True)
class DelayTask:
    """One delay sweep's settings, passed explicitly to workers."""

    region: RegionTask
    nu_x: np.ndarray          # flattened points
    nu_y: np.ndarray
    grid_shape: tuple
    at: str
    method: str
    max_pencil_states: int


@dataclass(frozen=True)
class DelayScenarioResult:
    """Delay margins of one scenario over its ν grid.

    Attributes
    ----------
    params : dict
    tau : ndarray
        Delay margin t_d [s] per ν point (0: unstable without delay; inf: stable for all τ).
    omega : ndarray
        Crossing frequency [rad/s] (NaN where t_d is 0 or inf).
    status : ndarray of str
        ``finite``, ``unstable_at_zero`` or ``delay_independent``.
    method : str
        Method used (``pencil`` or ``frequency``).
    """

    params: dict
    tau: np.ndarray
    omega: np.ndarray
    status: np.ndarray
    method: str


@dataclass(frozen=True)
class DelayResult:
    """A delay-margin sweep; scenarios in C order over ``extra_axes``."""

    name: str
    config_yaml: str
    extra_axes: list
    nu_axes: list             # [nu] on the diagonal, [nu_x, nu_y] for the full grid
    at: str
    scenarios: list = field(repr=False)
    points: Optional[np.ndarray] = None   # explicit (nu_x, nu_y) points (--nu), else None

    @property
    def shape(self) -> tuple:
        return tuple(a.values.size for a in self.extra_axes)

    def stacked(self, attr: str) -> np.ndarray:
        """Stack a per-scenario array attribute into shape ``extra_shape + grid_shape``.

        Parameters
        ----------
        attr : str
            ``"tau"`` [s], ``"omega"`` [rad/s] or ``"status"`` (fields of
            :class:`DelayScenarioResult`).

        Returns
        -------
        numpy.ndarray
            Shape ``self.shape`` (the extra axes) followed by the ν grid shape: ``(n_nu,)`` on
            the diagonal or for ``--nu`` points, ``(n_nu_x, n_nu_y)`` for ``grid: full``.

        Examples
        --------
        >>> from ocmsweep.config.spec import parse_config
        >>> cfg = parse_config({"name": "two_state",       # Eq. (29), Fig. 5 perturbation
        ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
        ...     "plant": {"perturbation": {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}},
        ...     "sweep": {"nu_x": [0.1, 1.0, 1.5], "delta_A": [0.0, 0.05]}})
        >>> r = run_delay(cfg, jobs=1)
        >>> r.stacked("tau").shape           # (delta_A, nu)
        (2, 3)
        >>> r.stacked("status")[1]           # nu = 1.5 > 1.1767 is unstable without delay
        array(['finite', 'finite', 'unstable_at_zero'], dtype='<U16')
        """
        items = [np.asarray(getattr(s, attr)) for s in self.scenarios]
        return np.stack(items).reshape(self.shape + items[0].shape)


def run_delay(cfg: Config, *, nu: Optional[list] = None, jobs: int = JOBS,
              backend: Optional[Backend] = None, method: Optional[str] = None,
              chunk_size: Optional[int] = None, completed: Optional[dict] = None,
              on_chunk: Optional[Callable[[int, list], None]] = None,
              progress: Optional[Callable[[int, int], None]] = None) -> DelayResult:
    """Delay margins over the config's ν grid (or the explicit diagonal points ``nu``).

    Each scenario of the ``delta_*``/``rho`` axes gets its own OCM design; the delay margin
    t_d of the asymptotic loop with the delay at ``delay.at`` (Eq. 22) is computed at every
    ν point by :func:`ocmsweep.core.delay.delay_margin_curve`.  The ν points are the
    ``nu_x`` axis on the diagonal ``nu_x = nu_y`` (``delay.grid: diagonal``; ``nu_y = inf``,
    i.e. no ``K_y`` term, with ``design.adapt_y: false``), the whole ``(nu_x, nu_y)`` grid
    (``delay.grid: full``), or the explicit diagonal points ``nu``.  The first scenario's
    first point is evaluated in this process before any worker starts (fail fast).

    Parameters
    ----------
    cfg : Config
        A validated config (``delay`` section: ``at``, ``method``, ``grid``,
        ``max_pencil_states``).
    nu : list of float, optional
        Evaluate only these diagonal points ``nu_x = nu_y = nu`` (``--nu``).
    jobs : int
        Local worker processes (when ``backend`` is not given).
    backend : Backend, optional
        Where to run (default: loky with ``jobs`` processes).
    method : str, optional
        Overrides ``delay.method`` (``auto``, ``pencil``, ``frequency``).
    chunk_size, completed, on_chunk, progress
        As :func:`ocmsweep.sweeps.engine.run_chunks` (resumable sweeps; items are
        scenarios).

    Returns
    -------
    DelayResult
        ``points`` holds the explicit ``(nu_x, nu_y)`` pairs when ``nu`` is given.

    Raises
    ------
    ConfigError
        ``--nu`` for an empty list or values that are not finite and > 0; ``--method`` for
        an unknown method; anything :func:`~ocmsweep.sweeps.region.build_region_task`
        refuses.
    OcmSweepError
        When a scenario's design or delay computation fails (message names the scenario).

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "two_state",       # Eq. (29), Fig. 5 perturbation
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "plant": {"perturbation": {"delta_A": 0.05, "delta_B": -0.05, "delta_C": -0.05}},
    ...     "sweep": {"nu_x": [0.1, 1.0, 1.5], "delta_A": [0.0, 0.05]}})
    >>> r = run_delay(cfg, jobs=1)
    >>> [a.name for a in r.nu_axes], r.scenarios[0].method
    (['nu'], 'pencil')
    >>> r.stacked("tau").round(4)        # t_d [s] over (delta_A, nu)
    array([[0.0436, 0.1687, 0.1898],
           [0.0437, 0.1697, 0.    ]])
    >>> run_delay(cfg, jobs=1, nu=[0.5]).stacked("tau").round(4)
    array([[0.1273],
           [0.1278]])
    """
    region, extra, nu_x_axis, nu_y_axis = build_region_task(cfg)
    d = cfg.delay
    adapt_y = cfg.design.adapt_y
    if nu is not None:
        vals = np.asarray(nu, dtype=float)
        if vals.size == 0 or not np.all(np.isfinite(vals)) or np.any(vals <= 0):
            raise ConfigError(f"nu must be finite and > 0, got {list(nu)}", key="--nu")
        axes = [ResolvedAxis("nu", vals, "1", "OCM parameter nu = nu_x = nu_y")]
        nx, ny, shape = vals, (vals if adapt_y else np.full(vals.shape, np.inf)), vals.shape
    elif d.grid == "full" and nu_y_axis is not None:
        NX, NY = np.meshgrid(nu_x_axis.values, nu_y_axis.values, indexing="ij")
        axes = [nu_x_axis, nu_y_axis]
        nx, ny, shape = NX.ravel(), NY.ravel(), NX.shape
    else:
        vals = nu_x_axis.values
        axes = [ResolvedAxis("nu", vals, "1", "OCM parameter nu = nu_x = nu_y" if adapt_y
                             else "OCM parameter nu_x (no K_y adaptation)")]
        nx, ny, shape = vals, (vals if adapt_y else np.full(vals.shape, np.inf)), vals.shape
    if method is not None and method not in ("auto", "pencil", "frequency"):
        raise ConfigError(f"must be auto, pencil or frequency, got {method!r}", key="--method")
    task = DelayTask(region=region, nu_x=nx, nu_y=ny, grid_shape=shape, at=d.at,
                     method=method or d.method, max_pencil_states=d.max_pencil_states)
    scenarios = scenario_grid(extra)
    backend = backend or Backend("loky", jobs=jobs)
    evaluate_delay_scenario(task, scenarios[0], probe=True)      # fail fast on bad input
    results = run_chunks(evaluate_delay_scenario, task, scenarios, backend=backend,
                         chunk_size=chunk_size, completed=completed, on_chunk=on_chunk,
                         progress=progress)
    points = np.column_stack([nx, ny]) if nu is not None else None
    return DelayResult(name=cfg.name, config_yaml=config_to_yaml(cfg), extra_axes=extra,
                       nu_axes=axes, at=d.at, scenarios=results, points=points)


def evaluate_delay_scenario(task: DelayTask, params: dict, probe: bool = False) -> DelayScenarioResult:
    """Design one scenario and compute t_d, ω at every ν point (``probe``: first point only)."""
    r = task.region
    w = r.weights
    rho = params.get("rho", w.rho)
    try:
        design = design_ocm(r.model, Q_lqr=w.Q_lqr, R_lqr=w.R_lqr, Q_est=w.Q_est, R_est=w.R_est,
                            Q_lyap=w.Q_lyap, rho=None if rho is None or np.isinf(rho) else rho,
                            G_x=w.G_x, A_ref=w.A_ref)
        plant = perturb(r.plant_base, **scenario_perturbation(r.perturbation, params))
        k = 1 if probe else task.nu_x.size
        curve = delay_margin_curve(design, plant, task.nu_x[:k], task.nu_y[:k], at=task.at,
                                   method=task.method, adapt_y=w.adapt_y,
                                   max_pencil_states=task.max_pencil_states)
    except OcmSweepError as exc:
        if params:
            where = ", ".join(f"{k}={v:g}" for k, v in params.items())
            raise type(exc)(f"{exc.message} (scenario {where})", key=exc.key) from None
        raise
    shape = (k,) if probe else task.grid_shape
    return DelayScenarioResult(params=dict(params), tau=curve.tau.reshape(shape),
                               omega=curve.omega.reshape(shape),
                               status=np.asarray(curve.status).reshape(shape), method=curve.method)
