"""Config sections of the time-domain commands: ``simulation``, ``verify``, ``transient``.

These pydantic v2 models are attached to :class:`ocmsweep.config.Config` as optional
fields.  Every model forbids unknown keys.  A *run* (:class:`RunSpec`) holds the settings of
one adaptive simulation (Eqs. 1-7); every field is optional so that a case can override the
section's ``defaults`` key by key (what is set explicitly in a case wins; ``rho: null`` set
explicitly means "no LTR").  Shapes (Γ against the number of states, x(0) against the
plant) are checked later, when the model is known (:mod:`ocmsweep.sweeps.simulation`).

This module must not import :mod:`ocmsweep.config` (which imports it).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import Field, field_validator, model_serializer, model_validator

from .base import Perturbation, RangeAxis, Strict, one_value_list

#: Largest ``verify.factors`` / ``search.max_factor`` (multiples of a predicted boundary).
MAX_VERIFY_FACTOR = 100.0

__all__ = [
    "RunSpec",
    "CaseSpec",
    "SimulationSpec",
    "VerifySpec",
    "SearchSpec",
    "TransientSpec",
    "RangeAxisSpec",
    "LimitsSpec",
    "CommandSpec",
    "merge_runs",
]

Number = Union[float, int]
GammaSpec = Union[Number, list[Number], list[list[Number]]]
VectorSpec = Union[Number, list[Number]]
MatrixLike = Union[Number, list[Number], list[list[Number]]]


_Strict = Strict



def _finite(v, what="must be a finite number"):
    if v is not None and not math.isfinite(v):
        raise ValueError(what)
    return v


PerturbationSpec = Perturbation



class ChainSpec(_Strict):
    """A chain of neighbouring inputs with limited relative deflection (Eq. 33)."""

    channels: list[int] = Field(min_length=2)
    max_step: VectorSpec
    mode: Literal["position", "difference"] = "position"


class Eq33Spec(_Strict):
    """The flap limits of Eq. (33): first channel ±absolute, neighbours ±relative."""

    channels: list[int] = Field(default_factory=lambda: [0, 1, 2, 3], min_length=2)
    absolute: float = Field(default=35.0, gt=0)
    relative: float = Field(default=2.0, gt=0)
    mode: Literal["difference", "position"] = "difference"


class LimitsSpec(_Strict):
    """Input limits on what reaches the plant: per-channel bounds, then relative chains.

    Give ``bound`` (symmetric) or ``lower``/``upper`` (scalars or one per input), optional
    ``chains``; or ``eq33`` for the paper's flap limits.
    """

    lower: Optional[VectorSpec] = None
    upper: Optional[VectorSpec] = None
    bound: Optional[VectorSpec] = None
    chains: list[ChainSpec] = Field(default_factory=list)
    eq33: Optional[Eq33Spec] = None

    @model_validator(mode="after")
    def _one_kind(self):
        if self.eq33 is not None and (self.lower is not None or self.upper is not None
                                      or self.bound is not None or self.chains):
            raise ValueError("give either eq33 or lower/upper/bound/chains")
        if self.bound is not None and (self.lower is not None or self.upper is not None):
            raise ValueError("give either bound or lower/upper")
        return self


class CommandSpec(_Strict):
    """A tracking command ``r(t)`` (q channels).

    ``kind: step`` (``amplitude`` from ``t_start``), ``doublet`` (+amplitude for ``width`` s,
    then -amplitude for ``width`` s) or ``samples`` (``file``: CSV/whitespace table whose first
    column is time [s] and the next q columns the channels; relative paths are relative to
    the config file).  ``B_ref`` (n_c × q; default ``B_c``) drives the reference model;
    ``B_plant``, ``B_obs``, ``K_ff`` optionally inject ``r`` into the plant, the observer and
    the baseline law.
    """

    kind: Literal["step", "doublet", "samples"]
    amplitude: Optional[VectorSpec] = None
    t_start: float = 0.0
    width: Optional[float] = None
    file: Optional[str] = None
    B_ref: Optional[MatrixLike] = None
    B_plant: Optional[MatrixLike] = None
    B_obs: Optional[MatrixLike] = None
    K_ff: Optional[MatrixLike] = None

    @model_validator(mode="after")
    def _kind_fields(self):
        if self.kind in ("step", "doublet") and self.amplitude is None:
            raise ValueError(f"a {self.kind} command needs 'amplitude'")
        if self.kind == "doublet" and not (self.width is not None and self.width > 0):
            raise ValueError("a doublet needs 'width' > 0 [s]")
        if self.kind == "samples" and not self.file:
            raise ValueError("a samples command needs 'file'")
        if self.kind != "samples" and self.file:
            raise ValueError("'file' is only used by kind: samples")
        return self


class RunSpec(_Strict):
    """Settings of one adaptive simulation; unset fields fall back to the defaults.

    Attributes
    ----------
    perturbation : replaces ``plant.perturbation``.
    rho : LTR parameter (Eq. 31); ``null`` is no LTR; replaces ``design.kalman.rho``.
    nu : sets ``nu_x = nu_y``; ``nu_x``/``nu_y`` individually (≥ 0; 0 is MRAC).
    gamma_x, gamma_y : learning rates (scalar × I, diagonal list or full symmetric PSD matrix).
    gamma_scale : factor on both Γ.
    tau : input delay [s] at the plant and observer inputs.
    t_final : run length [s]; x0, x_hat0 : initial plant/observer states.
    limits, command, observer_input : see :mod:`ocmsweep.core.simulate`.
    step_safety, dt, record_every : integrator step control.
    method : ``fixed`` (default: Strang splitting, step ``dt``) or ``adaptive``
        (error-controlled ARK4(3)6L[2]SA, samples every ``record_every · dt``).
    rtol, atol : local error tolerances of the adaptive method (default 3e-6, 1e-9).
    divergence_threshold : a run stops when ‖[x; x̂; x_ref]‖ exceeds it.
    growth_fraction : last part of the run used for the growth rate.
    allow_divergence : a diverging run is expected (no non-zero exit status).
    """

    perturbation: Optional[PerturbationSpec] = None
    rho: Optional[float] = None
    nu: Optional[float] = Field(default=None, ge=0)
    nu_x: Optional[float] = Field(default=None, ge=0)
    nu_y: Optional[float] = Field(default=None, ge=0)
    gamma_x: Optional[GammaSpec] = None
    gamma_y: Optional[GammaSpec] = None
    gamma_scale: Optional[float] = Field(default=None, ge=0)
    tau: Optional[float] = Field(default=None, ge=0)
    t_final: Optional[float] = Field(default=None, gt=0)
    x0: Optional[Annotated[list[float], one_value_list]] = None
    x_hat0: Optional[Annotated[list[float], one_value_list]] = None
    limits: Optional[LimitsSpec] = None
    command: Optional[CommandSpec] = None
    observer_input: Optional[Literal["commanded", "applied"]] = None
    step_safety: Optional[float] = Field(default=None, gt=0)
    dt: Optional[float] = Field(default=None, gt=0)
    record_every: Optional[int] = Field(default=None, ge=1)
    method: Optional[Literal["adaptive", "fixed"]] = None
    rtol: Optional[float] = Field(default=None, gt=0, lt=1)
    atol: Optional[float] = Field(default=None, gt=0)
    divergence_threshold: Optional[float] = Field(default=None, gt=0)
    growth_fraction: Optional[float] = Field(default=None, gt=0, le=1)
    allow_divergence: Optional[bool] = None

    @field_validator("rho")
    @classmethod
    def _rho(cls, v):
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise ValueError(f"must be > 0 (or null for no LTR), got {v}")
        return v

    @field_validator("nu", "nu_x", "nu_y", "gamma_scale", "tau", "t_final", "dt",
                     "divergence_threshold", "step_safety", "rtol", "atol")
    @classmethod
    def _fin(cls, v):
        return _finite(v)

    @field_validator("x0", "x_hat0")
    @classmethod
    def _fin_list(cls, v):
        if v is not None and not all(math.isfinite(x) for x in v):
            raise ValueError("must be finite numbers")
        return v

    @model_validator(mode="after")
    def _nu_kind(self):
        if self.nu is not None and (self.nu_x is not None or self.nu_y is not None):
            raise ValueError("give either nu or nu_x/nu_y")
        return self

    @model_serializer(mode="wrap")
    def _set_fields_only(self, handler):
        """Dump only the run fields set explicitly (an explicit ``null`` included).

        What is set is what :func:`merge_runs` merges: an unset field falls back to the
        section's ``defaults``, an explicit ``null`` overrides them.  Writing the unset
        fields as ``null`` would turn them into explicit overrides when read back, so the
        resolved config's YAML would not give back the same cases.
        """
        data = handler(self)
        if not isinstance(data, dict):
            return data
        return {k: v for k, v in data.items()
                if k in self.model_fields_set or k not in RunSpec.model_fields}


class CaseSpec(RunSpec):
    """One named simulation case (a :class:`RunSpec` with a name)."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""

    @field_validator("name")
    @classmethod
    def _not_reserved(cls, v):
        if v == "sim":
            raise ValueError("'sim' is reserved: <name>_sim.png is the plot of all cases "
                             "(a case's plot is <name>_<case>.png)")
        return v


class SimulationSpec(_Strict):
    """``simulation:`` — cases run by ``ocmsweep simulate`` (defaults merged into each)."""

    defaults: RunSpec = Field(default_factory=RunSpec)
    cases: list[CaseSpec] = Field(min_length=1)

    @model_validator(mode="after")
    def _unique(self):
        names = [c.name for c in self.cases]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"case names must be unique, repeated: {dup}")
        return self


class SearchSpec(_Strict):
    """Where the simulation's own boundary lies: ``points`` values per round, ``rounds``
    rounds, searching from the predicted boundary up to ``max_factor`` times it."""

    enabled: bool = True
    max_factor: float = Field(default=4.0, gt=1, le=MAX_VERIFY_FACTOR)
    points: int = Field(default=8, ge=2)
    rounds: int = Field(default=2, ge=1)


class VerifySpec(_Strict):
    """``verify:`` — simulate both sides of each predicted boundary.

    ``nu_boundaries``: check every critical ν on ``nu_x = nu_y`` (from the exact intervals);
    ``tau_at_nu``: check the delay margin t_d at these diagonal ν; ``factors``: multiples of
    each boundary simulated; ``amplitudes``: multiples of ``x0`` (the adaptive loop is
    nonlinear); ``tolerance``: growth rate [1/s] above which a run counts as unstable.
    """

    run: RunSpec = Field(default_factory=RunSpec)
    nu_boundaries: bool = True
    tau_at_nu: Annotated[list[float], one_value_list] = Field(default_factory=list)
    factors: Annotated[list[float], one_value_list] = Field(
        default_factory=lambda: [0.8, 1.25], min_length=1)
    amplitudes: Annotated[list[float], one_value_list] = Field(
        default_factory=lambda: [1.0], min_length=1)
    tolerance: float = 0.0
    search: SearchSpec = Field(default_factory=SearchSpec)

    @field_validator("tau_at_nu", "factors", "amplitudes")
    @classmethod
    def _positive(cls, v):
        if not all(math.isfinite(x) and x > 0 for x in v):
            raise ValueError("values must be finite and > 0")
        return v

    @field_validator("factors")
    @classmethod
    def _not_one(cls, v):
        if any(x > MAX_VERIFY_FACTOR for x in v):
            raise ValueError(f"factors multiply the predicted boundary; at most "
                             f"{MAX_VERIFY_FACTOR:g} (got {max(v):.3g})")
        if any(x == 1 for x in v):
            raise ValueError("a factor of exactly 1 sits on the boundary; use e.g. 0.8, 1.25")
        return v


RangeAxisSpec = RangeAxis


AxisLike = Annotated[Union[RangeAxisSpec, list[float]], one_value_list]


class TransientSpec(_Strict):
    """``transient:`` — transient metrics over a (tau, gamma_scale, nu) grid.

    ``nu`` (ν_x = ν_y, ≥ 0), ``gamma_scale`` (≥ 0, multiplies Γ_x and Γ_y) and ``tau`` (≥ 0 [s])
    axes; ``settling_fraction``: settled once |y - y_end| stays within this fraction of its
    peak; ``activity_frequency``: control activity is the RMS of the part of u above this
    frequency [Hz]; ``max_batch``: grid points integrated together; ``memory_mb``: history
    memory budget per batch (the batch shrinks to fit).
    """

    run: RunSpec = Field(default_factory=RunSpec)
    nu: AxisLike = Field(default_factory=lambda: [0.0, 0.01, 0.1, 1.0])
    gamma_scale: AxisLike = Field(default_factory=lambda: [1.0])
    tau: AxisLike = Field(default_factory=lambda: [0.0])
    settling_fraction: float = Field(default=0.02, gt=0, lt=1)
    activity_frequency: float = Field(default=10.0, gt=0)
    max_batch: int = Field(default=128, ge=1)
    memory_mb: float = Field(default=256.0, gt=0)

    @field_validator("nu", "gamma_scale", "tau")
    @classmethod
    def _nonneg(cls, v):
        # a range axis is checked by its bounds: building it could allocate (num: 1e9)
        vals = (np.asarray(v.log if v.log is not None else v.linear, dtype=float)
                if isinstance(v, RangeAxisSpec) else np.asarray(v, dtype=float))
        if vals.size == 0:
            raise ValueError("must list at least one value")
        if not np.all(np.isfinite(vals)) or np.any(vals < 0):
            raise ValueError("values must be finite and >= 0")
        return v


def merge_runs(*runs: Optional[RunSpec]) -> dict:
    """Merge run specs left to right: explicitly set fields of later specs win.

    Only fields set explicitly in a spec count (``model_fields_set``), so an explicit
    ``rho: null`` in a later spec overrides an earlier ``rho``.  ``nu`` and the pair
    ``nu_x``/``nu_y`` exclude each other: a spec that sets ``nu`` drops earlier
    ``nu_x``/``nu_y``, and one that sets ``nu_x`` or ``nu_y`` drops an earlier ``nu``.

    Parameters
    ----------
    *runs : RunSpec or None
        The specs in increasing priority (e.g. section defaults, then a case); ``None``
        entries are skipped.

    Returns
    -------
    dict
        The explicitly set fields by name (nested pydantic models such as ``limits`` or
        ``command`` are kept as models).

    Examples
    --------
    >>> merged = merge_runs(RunSpec(nu=1.0, t_final=5), None, RunSpec(nu_x=2.0))
    >>> sorted(merged.items())
    [('nu_x', 2.0), ('t_final', 5.0)]
    >>> merge_runs(RunSpec(nu_x=2.0, nu_y=3.0), RunSpec(nu=1.0))
    {'nu': 1.0}
    >>> merge_runs(RunSpec(rho=2.0), RunSpec(rho=None))     # explicit null: no LTR
    {'rho': None}
    """
    out: dict = {}
    for r in runs:
        if r is None:
            continue
        for name in r.model_fields_set:
            if name in RunSpec.model_fields:
                out[name] = getattr(r, name)
        if "nu" in r.model_fields_set:
            out.pop("nu_x", None)
            out.pop("nu_y", None)
        elif {"nu_x", "nu_y"} & r.model_fields_set:
            out.pop("nu", None)
    return out
