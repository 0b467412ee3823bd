"""Schemas of the JSON summaries stored in result files (``summary_json``), checked on resume.

``--resume`` against a complete result returns the summary stored in the file instead of
recomputing it.  The file may have been edited, damaged or made by someone else, so the
summary is validated here, field by field, before anything uses it: the same structure as
``docs/json/<command>.schema.json`` (strict JSON types: a number is not a string or a
boolean, no unknown keys).  A summary that does not fit is refused with one line naming the
file and the field.
"""

from __future__ import annotations

import json
from typing import Annotated, Literal, Optional, Union

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictFloat, StrictInt, \
    StrictStr, ValidationError

from ..errors import ConfigError

__all__ = ["SUMMARY_MODELS", "validate_summary"]

Num = Union[StrictInt, StrictFloat]
OptNum = Optional[Num]
Interval = Annotated[list[OptNum], Field(min_length=2, max_length=2)]


class _Summary(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class _Scenario(_Summary):
    params: dict[StrictStr, OptNum]
    s_stable: list[Interval]
    nu_diagonal_stable: list[Interval]
    nu_critical: list[Num]
    max_stable_nu: Optional[Num] = None
    max_stable_nu_status: Optional[Literal["bounded", "unbounded", "none"]] = None
    baseline_stable: StrictBool
    observer_gain_norm: Num
    model_difference_norm: OptNum


class RegionSummary(_Summary):
    """``summary_json`` of ``region`` (docs/json/region.schema.json)."""

    name: StrictStr
    sigma: Num
    axes: list[StrictStr]
    scenarios: list[_Scenario]
    files: Optional[list[StrictStr]] = None


class _DelayPoint(_Summary):
    nu_x: OptNum
    nu_y: OptNum
    params: dict[StrictStr, OptNum]
    delay_margin: OptNum = Field(ge=0)
    omega: OptNum
    status: Literal["finite", "unstable_at_zero", "delay_independent"]


class DelaySummary(_Summary):
    """``summary_json`` of ``delay-margin`` (docs/json/delay-margin.schema.json)."""

    name: StrictStr
    delay_at: StrictStr
    axes: list[StrictStr]
    method: StrictStr
    points: list[_DelayPoint]
    files: Optional[list[StrictStr]] = None


class _BoundaryRow(_Summary):
    altitude_ft: Num
    flutter_mach: OptNum
    omega: OptNum
    n_modes: StrictInt


class FlutterSummary(_Summary):
    """``summary_json`` of ``flutter`` (docs/json/flutter.schema.json)."""

    name: StrictStr
    kind: Literal["aircraft", "wing"]
    boundary: Optional[list[_BoundaryRow]] = None
    flutter_speed: OptNum = None
    flutter_omega: OptNum = None
    divergence_speed: OptNum = None
    density: Optional[Num] = None
    files: Optional[list[StrictStr]] = None


class _TransientAxes(_Summary):
    tau: list[Num]
    gamma_scale: list[Num]
    nu: list[Num]


class _TransientPoint(BaseModel):
    model_config = ConfigDict(extra="allow", strict=True)

    tau: Num
    gamma_scale: Num
    nu: Num
    diverged: StrictBool
    converged: Optional[StrictBool] = None

    def model_post_init(self, _context) -> None:
        for k, v in (self.model_extra or {}).items():
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
                raise ValueError(f"metric {k!r} must be a number or null")


class _TransientConvergence(_Summary):
    max_relative_change: OptNum
    n_not_converged: StrictInt
    converged: StrictBool


class TransientSummary(_Summary):
    """``summary_json`` of ``transient`` (docs/json/transient.schema.json)."""

    name: StrictStr
    axes: _TransientAxes
    settling_fraction: Optional[Num] = None
    activity_frequency_hz: Optional[Num] = None
    points: list[_TransientPoint]
    convergence: Optional[_TransientConvergence] = None
    files: Optional[list[StrictStr]] = None


_TYPE_TAGS = {"int", "float", "str", "bool", "none"}

#: Command → schema of its stored summary.
SUMMARY_MODELS = {"region": RegionSummary, "delay-margin": DelaySummary,
                  "flutter": FlutterSummary, "transient": TransientSummary}


def validate_summary(command: str, text, *, path, key: str = "--resume") -> dict:
    """Decode ``summary_json`` and check it against the schema of ``command``.

    Parameters
    ----------
    command : str
        ``region``, ``delay-margin``, ``flutter`` or ``transient`` (others: only checked to
        be a JSON object).
    text : str or bytes
        The stored attribute.
    path : str or Path
        The result file (messages).
    key : str
        Error key.

    Returns
    -------
    dict
        The decoded summary, unchanged.

    Raises
    ------
    ConfigError
        Not text, not JSON, not an object, or a field of the wrong type or missing.

    Examples
    --------
    >>> validate_summary("flutter", '{"name": "w", "kind": "wing", "flutter_speed": 137.7}',
    ...                  path="w.h5")["flutter_speed"]
    137.7
    >>> validate_summary("flutter", '{"name": "w", "kind": "wing", "flutter_speed": "fast"}',
    ...                  path="w.h5")                  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: --resume: w.h5 holds a damaged summary (summary_json.flutter_speed: Input should be a valid integer); remove it or run without --resume
    """
    def bad(why):
        return ConfigError(f"{path} holds a damaged summary ({why}); remove it or run "
                           "without --resume", key=key)

    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError:
            raise bad("summary_json is not UTF-8 text") from None
    if not isinstance(text, str):
        raise bad("summary_json is not a text attribute")
    try:
        data = json.loads(text)
    except (ValueError, RecursionError):
        raise bad("summary_json is not JSON") from None
    if not isinstance(data, dict):
        raise bad("summary_json is not a JSON object")
    model = SUMMARY_MODELS.get(command)
    if model is not None:
        try:
            model.model_validate(data)
        except ValidationError as exc:
            err = exc.errors()[0]
            loc = ".".join(str(p) for p in ("summary_json", *err["loc"])
                           if not (isinstance(p, str) and (p in _TYPE_TAGS or "[" in p)))
            raise bad(f"{loc}: {err['msg'].splitlines()[0]}") from None
    return data
