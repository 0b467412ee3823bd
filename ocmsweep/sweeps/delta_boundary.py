"""``region`` with ``delta_boundary:``: exact stability boundaries in a plane of two δ axes.

The region sweep already gives, per scenario (a point of the two ``delta_*`` axes), the exact
stable set of ``s`` (Eq. 17); at the fixed ν of ``delta_boundary`` this is the exact stable
map over the grid.  :func:`run_delta_boundary` adds the boundary between grid points as
curves (:func:`ocmsweep.core.delta_boundary.delta_plane_boundary`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config.spec import PERTURBATION_AXES, Config, ResolvedAxis, resolve_axes
from ..core.delta_boundary import DeltaPlane, delta_plane_boundary
from ..core.ocm import s_from_nu
from ..core.stability import in_intervals
from ..errors import ConfigError
from .region import RegionResult, build_region_task
from .tune import task_design

__all__ = ["DeltaBoundaryResult", "check_delta_boundary", "run_delta_boundary"]


@dataclass(frozen=True)
class DeltaBoundaryResult:
    """Boundary curves of the stable set in a plane of two perturbations at fixed ν.

    Attributes
    ----------
    axes : tuple of ResolvedAxis
        The two ``delta_*`` sweep axes (the plane's grid; their ranges are the box).
    nu_x, nu_y : float
        The fixed ν (``nu_y`` inf without ``K_y``).
    s : float
        ``s = 1/nu_x + 1/nu_y`` [-] (Eq. 17).
    stable : ndarray of bool, shape (n_a, n_b)
        Exact stability at the grid points (from the scenarios' exact s-intervals).
    curves : list of ndarray, each (k, 2)
        ``(δ_a, δ_b)`` points on the boundary (``|max Re λ(A_cl∞)| ≤ 1e-10`` at each).
    max_residual : float
        Largest ``|max Re λ|`` [1/s] over all curve points (0 without curves).
    """

    axes: tuple
    nu_x: float
    nu_y: float
    s: float
    stable: np.ndarray
    curves: list = field(default_factory=list)
    max_residual: float = 0.0


def check_delta_boundary(cfg: Config) -> tuple:
    """The two ``delta_*`` axes of a region config with ``delta_boundary`` (raise if not two).

    Parameters
    ----------
    cfg : Config

    Returns
    -------
    tuple of ResolvedAxis
        The two axes (empty when the config has no ``delta_boundary``).

    Raises
    ------
    ConfigError
        ``delta_boundary`` when the sweep does not have exactly two ``delta_*`` axes of at
        least two values each and no ``rho`` axis; ``delta_boundary.nu_y`` without ``K_y``.

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "t",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "sweep": {"nu_x": [1.0], "delta_A": [0.0, 0.1]}, "delta_boundary": {"nu": 1.0}})
    >>> check_delta_boundary(cfg)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: delta_boundary: needs exactly two delta_* sweep axes (each with at least two values) and no rho axis; the sweep has delta_A
    """
    db = cfg.delta_boundary
    if db is None:
        return ()
    extra, _, _ = resolve_axes(cfg)
    deltas = [a for a in extra if a.name in PERTURBATION_AXES]
    if len(deltas) != 2 or len(extra) != 2 or any(a.values.size < 2 for a in deltas):
        have = ", ".join(a.name for a in extra) or "no scenario axes"
        raise ConfigError("needs exactly two delta_* sweep axes (each with at least two "
                          f"values) and no rho axis; the sweep has {have}", key="delta_boundary")
    if db.nu_y is not None and not cfg.design.adapt_y:
        raise ConfigError("K_y is not adapted (design.adapt_y: false); remove nu_y",
                          key="delta_boundary.nu_y")
    return tuple(deltas)


def run_delta_boundary(cfg: Config, result: RegionResult) -> DeltaBoundaryResult:
    """The exact boundary curves in the plane of the two δ axes at ``delta_boundary``'s ν.

    Parameters
    ----------
    cfg : Config
        The region config with a ``delta_boundary`` section.
    result : RegionResult
        Its region sweep (the exact s-intervals of every scenario).

    Returns
    -------
    DeltaBoundaryResult

    Examples
    --------
    Eq. (29) at ν = 1 over δ_A ∈ [0, 0.2], δ_B ∈ [-0.2, 0] (δ_C = -0.05):

    >>> from ocmsweep.config.spec import parse_config
    >>> from ocmsweep.sweeps.region import run_region
    >>> cfg = parse_config({"name": "t",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "plant": {"perturbation": {"delta_C": -0.05}},
    ...     "sweep": {"nu_x": [1.0], "delta_A": {"linear": [0, 0.2], "num": 5},
    ...               "delta_B": {"linear": [-0.2, 0], "num": 5}},
    ...     "delta_boundary": {"nu": 1.0}})
    >>> db = run_delta_boundary(cfg, run_region(cfg, jobs=1))
    >>> len(db.curves), db.max_residual <= 1e-9, bool(db.stable[0, -1]), bool(db.stable[-1, 0])
    (1, True, True, False)
    """
    a, b = check_delta_boundary(cfg)
    spec = cfg.delta_boundary
    adapt_y = cfg.design.adapt_y
    if spec.nu is not None:
        nu_x, nu_y = spec.nu, (spec.nu if adapt_y else np.inf)
    else:
        nu_x, nu_y = spec.nu_x, (spec.nu_y if spec.nu_y is not None else
                                 (spec.nu_x if adapt_y else np.inf))
    s = float(s_from_nu(nu_x, nu_y, adapt_y=adapt_y))
    stable = np.array([bool(in_intervals(s, sc.s_stable)) for sc in result.scenarios]
                      ).reshape(a.values.size, b.values.size)
    task, _, _, _ = build_region_task(cfg)
    plane = DeltaPlane(design=task_design(task), plant_base=task.plant_base,
                       base=dict(task.perturbation), names=(a.name, b.name),
                       lower=(float(a.values.min()), float(b.values.min())),
                       upper=(float(a.values.max()), float(b.values.max())), s=s)
    ia, ib = np.argsort(a.values), np.argsort(b.values)
    curves = delta_plane_boundary(plane, a.values[ia], b.values[ib], stable[np.ix_(ia, ib)],
                                  step=spec.step, max_points=spec.max_points)
    res = max((abs(plane.abscissa(p)) for c in curves for p in c), default=0.0)
    return DeltaBoundaryResult(axes=(a, b), nu_x=float(nu_x), nu_y=float(nu_y), s=s,
                               stable=stable, curves=curves, max_residual=float(res))
