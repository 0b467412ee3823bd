"""Config section of ``ocmsweep tune``: robust choice of ν over a box of perturbations.

The pydantic v2 models of the ``tune:`` section (attached to :class:`ocmsweep.config.Config`
as an optional field) and the size check run before anything is allocated.  Every model
forbids unknown keys.  This module must not import :mod:`ocmsweep.config.spec` (which
imports it).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import Field, field_validator, model_validator

from ..defaults import NU_LOG, NU_NUM
from ..errors import ConfigError
from .base import RangeAxis, Strict, one_value_list
from .limits import Resources, axis_length
from .simulation import RunSpec

__all__ = ["TuneSpec", "TuneSearchSpec", "TuneRequireSpec", "DeltaBoundarySpec", "tune_nu_values",
           "tune_evaluations", "check_tune_size"]

_NAMES = ("delta_A", "delta_B", "delta_C", "delta_D")


class TuneSearchSpec(Strict):
    """How the worst case over the box is searched (docs/tune.md).

    ``grid``: points per free axis of the grid for the robust stable set (ends included);
    ``starts``: local refinements per end and round; ``audit``: quasi-random points checked
    afterwards (scrambled Halton, ``seed``); ``candidate_grid`` and ``candidate_starts``:
    the same for the worst-case delay margin and tracking at each candidate ν.
    """

    grid: int = Field(default=5, ge=2, le=1001)
    starts: int = Field(default=3, ge=0, le=50)
    audit: int = Field(default=64, ge=0, le=1_000_000)
    candidate_grid: int = Field(default=3, ge=2, le=1001)
    candidate_starts: int = Field(default=2, ge=0, le=50)
    seed: int = Field(default=0, ge=0)


class TuneRequireSpec(Strict):
    """Requirements on the recommended ν: worst-case ``delay_margin`` ≥ [s], worst-case
    ``tracking`` ≤ (the relative H2 tracking error of docs/tune.md)."""

    delay_margin: Optional[float] = Field(default=None, ge=0)
    tracking: Optional[float] = Field(default=None, gt=0)

    @field_validator("delay_margin", "tracking")
    @classmethod
    def _finite(cls, v):
        if v is not None and not math.isfinite(v):
            raise ValueError("must be a finite number")
        return v


class TuneSpec(Strict):
    """``tune:`` — choose ν with worst-case guarantees over a box of plant perturbations.

    ``perturbations``: ``delta_A`` … ``delta_D`` as ``[lo, hi]`` (a free axis of the box) or a
    number (fixed); those not given keep ``plant.perturbation``.  ``nu``: the candidates
    (along ``nu_x = nu_y``, or along ``nu_x`` with a fixed ``nu_y``; with
    ``design.adapt_y: false`` along ``nu_x`` alone).  ``objective``: ``delay_margin``
    (maximise the worst-case t_d) or ``tracking`` (minimise the worst-case tracking error).
    ``require``: optional bounds the recommendation must meet.  ``boundary_factor``: the
    recommendation keeps this factor from the ends of the robust stable set (``ν/f`` and
    ``f ν`` robustly stable too; 1 allows a ν on the boundary).  ``check``: the adaptive run
    (a ``simulation`` run spec: Γ, x0, t_final, …) simulated at the recommended ν on the
    worst-case plant; without it no simulation is made.
    """

    perturbations: dict[str, Union[float, tuple[float, float]]] = Field(min_length=1)
    nu: Annotated[Union[RangeAxis, list[float]], one_value_list] = Field(
        default_factory=lambda: RangeAxis(log=NU_LOG, num=NU_NUM))
    nu_y: Optional[float] = Field(default=None, gt=0)
    boundary_factor: float = Field(default=1.25, ge=1, le=100)
    objective: Literal["delay_margin", "tracking"] = "delay_margin"
    require: TuneRequireSpec = Field(default_factory=TuneRequireSpec)
    search: TuneSearchSpec = Field(default_factory=TuneSearchSpec)
    check: Optional[RunSpec] = None

    @field_validator("perturbations")
    @classmethod
    def _box(cls, v):
        for name, val in v.items():
            if name not in _NAMES:
                raise ValueError(f"unknown perturbation {name!r} (use {', '.join(_NAMES)})")
            pair = (val,) if isinstance(val, (int, float)) else tuple(val)
            if not all(math.isfinite(x) for x in pair):
                raise ValueError(f"{name}: values must be finite numbers")
            if len(pair) == 2 and pair[0] > pair[1]:
                raise ValueError(f"{name}: needs [lower, upper] with lower <= upper, "
                                 f"got {list(pair)}")
        return v

    @field_validator("nu")
    @classmethod
    def _nu(cls, v):
        if isinstance(v, RangeAxis):
            lo, hi = v.log if v.log is not None else v.linear
            bad = [b for b in (lo, hi) if not b > 0]
        else:
            if len(v) == 0:
                raise ValueError("must list at least one value")
            bad = [b for b in v if not (math.isfinite(b) and b > 0)]
        if bad:
            raise ValueError(f"nu values must be finite numbers > 0, got {bad[0]}")
        return v

    @field_validator("nu_y")
    @classmethod
    def _nu_y(cls, v):
        if v is not None and not math.isfinite(v):
            raise ValueError("must be a finite number > 0 (omit it for nu_x = nu_y)")
        return v

    @model_validator(mode="after")
    def _check_nu(self):
        if self.check is not None and (self.check.nu is not None or self.check.nu_x is not None
                                       or self.check.nu_y is not None):
            raise ConfigError("the check runs at the recommended nu; remove nu/nu_x/nu_y",
                              key="tune.check")
        if self.check is not None and self.check.perturbation is not None:
            raise ConfigError("the check runs on the worst-case plant; remove perturbation",
                              key="tune.check.perturbation")
        return self


def tune_nu_values(spec: TuneSpec) -> np.ndarray:
    """The candidate ν values [-] of ``tune.nu``, sorted ascending and distinct.

    Parameters
    ----------
    spec : TuneSpec

    Returns
    -------
    ndarray

    Examples
    --------
    >>> tune_nu_values(TuneSpec(perturbations={"delta_A": [0, 0.1]}, nu=[2.0, 0.5, 2.0]))
    array([0.5, 2. ])
    """
    v = spec.nu.values() if isinstance(spec.nu, RangeAxis) else np.asarray(spec.nu, float)
    return np.unique(v)


def tune_evaluations(spec: TuneSpec) -> dict:
    """Exact evaluations a tune run needs, estimated before anything is allocated.

    The robust set needs ``grid^k`` grid points plus ``audit`` points (and the refinement,
    at most ``4 rounds × 2 ends × starts × 31 (k + 1)`` per interval end); each candidate ν
    ``candidate_grid^k`` plus ``candidate_starts × 41 (k + 1)`` delay margins and as many
    H2 norms (``k`` free axes).

    Parameters
    ----------
    spec : TuneSpec

    Returns
    -------
    dict
        ``k``, ``robust`` (stable-set evaluations), ``per_candidate``, ``candidates``,
        ``total``.

    Examples
    --------
    >>> e = tune_evaluations(TuneSpec(perturbations={"delta_A": [0, 0.1], "delta_B": [-0.1, 0]},
    ...                               nu=[0.5, 1.0]))
    >>> e["k"], e["robust"], e["per_candidate"], e["total"]
    (2, 2321, 255, 2831)
    """
    k = sum(1 for v in spec.perturbations.values()
            if not isinstance(v, (int, float)) and v[0] != v[1])
    s = spec.search
    robust = s.grid ** k + s.audit + 4 * 2 * s.starts * 31 * (k + 1)
    per = s.candidate_grid ** k + s.candidate_starts * 41 * (k + 1)
    n = axis_length(spec.nu)
    return {"k": k, "robust": robust, "per_candidate": per, "candidates": n,
            "total": robust + per * n}


def check_tune_size(tune: Optional[TuneSpec], limits: Resources) -> None:
    """Refuse a ``tune`` section whose search exceeds ``resources.max_model_evaluations``.

    Checked on the numbers of the config alone (grid sizes, candidates), before any grid
    is built.

    Parameters
    ----------
    tune : TuneSpec or None
    limits : Resources

    Raises
    ------
    ConfigError
        ``tune.search.grid``, ``tune.search.candidate_grid`` or ``tune.nu.num``: the estimate
        and the limit.

    Examples
    --------
    >>> spec = TuneSpec(perturbations={n: [0, 0.1] for n in _NAMES}, search={"grid": 1001})
    >>> check_tune_size(spec, Resources())
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: tune.search.grid: 1e+12 box points (1001 per axis, 4 axes) exceeds resources.max_model_evaluations (1e+06)
    """
    if tune is None:
        return
    e = tune_evaluations(tune)
    lim = limits.max_model_evaluations
    s = tune.search
    if s.grid ** e["k"] + s.audit > lim:
        raise ConfigError(f"{s.grid ** e['k'] + s.audit:.3g} box points ({s.grid} per axis, "
                          f"{e['k']} axes) exceeds resources.max_model_evaluations ({lim:.3g})",
                          key="tune.search.grid")
    if e["per_candidate"] > lim:
        raise ConfigError(f"{e['per_candidate']:.3g} evaluations per candidate "
                          f"({s.candidate_grid} per axis, {e['k']} axes) exceeds "
                          f"resources.max_model_evaluations ({lim:.3g})",
                          key="tune.search.candidate_grid")
    if e["total"] > lim:
        key = "tune.nu.num" if isinstance(tune.nu, RangeAxis) else "tune.nu"
        raise ConfigError(f"{e['total']:.3g} exact evaluations ({e['candidates']} candidates x "
                          f"{e['per_candidate']}) exceeds resources.max_model_evaluations "
                          f"({lim:.3g})", key=key)


class DeltaBoundarySpec(Strict):
    """``delta_boundary:`` — with ``region`` on exactly two ``delta_*`` sweep axes: the exact
    stability boundary of A_cl∞ in that plane at one fixed ν, as curves (docs/tune.md).

    ``nu`` (on ``nu_x = nu_y``; ``nu_x`` alone without ``K_y``) or ``nu_x`` and ``nu_y``;
    ``step``: initial continuation step as a fraction of the plane's box; ``max_points``:
    most curve points.
    """

    nu: Optional[float] = Field(default=None, gt=0)
    nu_x: Optional[float] = Field(default=None, gt=0)
    nu_y: Optional[float] = Field(default=None, gt=0)
    step: float = Field(default=0.01, gt=0, le=0.1)
    max_points: int = Field(default=5000, ge=10, le=1_000_000)

    @field_validator("nu", "nu_x", "nu_y")
    @classmethod
    def _finite(cls, v):
        if v is not None and not math.isfinite(v):
            raise ValueError("must be a finite number > 0")
        return v

    @model_validator(mode="after")
    def _one_nu(self):
        if (self.nu is None) == (self.nu_x is None):
            raise ValueError("give nu (nu_x = nu_y) or nu_x (with nu_y)")
        if self.nu is not None and self.nu_y is not None:
            raise ValueError("give either nu or nu_x/nu_y")
        return self
