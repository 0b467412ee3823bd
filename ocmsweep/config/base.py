"""Shared pydantic building blocks of the config schema (strict models, range axes)."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

__all__ = ["Strict", "RangeAxis", "Perturbation"]


class Strict(BaseModel):
    """Base of every config model: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid")


class RangeAxis(Strict):
    """``{log: [lo, hi], num: N}`` or ``{linear: [lo, hi], num: N}``."""

    log: Optional[tuple[float, float]] = None
    linear: Optional[tuple[float, float]] = None
    num: int = Field(ge=1)

    @model_validator(mode="after")
    def _one_kind(self):
        if (self.log is None) == (self.linear is None):
            raise ValueError("give exactly one of 'log' or 'linear'")
        lo, hi = self.log if self.log is not None else self.linear
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError("bounds must be finite numbers")
        if self.log is not None and not (lo > 0 and hi > 0):
            raise ValueError("log bounds must be > 0")
        return self

    def values(self) -> np.ndarray:
        if self.log is not None:
            return np.logspace(np.log10(self.log[0]), np.log10(self.log[1]), self.num)
        return np.linspace(self.linear[0], self.linear[1], self.num)


class Perturbation(Strict):
    """Multiplicative perturbation of the model (Section III.B)."""

    delta_A: float = 0.0
    delta_B: float = 0.0
    delta_C: float = 0.0
    delta_D: float = 0.0

    @field_validator("*")
    @classmethod
    def _finite(cls, v):
        if not math.isfinite(v):
            raise ValueError("must be a finite number")
        return v
