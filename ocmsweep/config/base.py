"""Shared pydantic building blocks of the config schema (strict models, range axes)."""

from __future__ import annotations

import difflib
import math
import typing
from typing import Annotated, Any, ClassVar, Literal, Optional, Union

import numpy as np
from pydantic_core import PydanticCustomError
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, field_validator,
                      model_validator)

__all__ = ["Strict", "RangeAxis", "Perturbation", "BooleanInput", "did_you_mean", "closest",
           "one_value_list"]


def did_you_mean(word: str, choices) -> str:
    """`` (did you mean 'x'?)`` for the choice closest to a misspelt ``word``, or ``""``.

    The choice is :func:`closest`'s.

    Parameters
    ----------
    word, choices
        As :func:`closest`.

    Returns
    -------
    str
        The hint with a leading space, or an empty string when nothing is close.

    Examples
    --------
    >>> did_you_mean("perturbaton", ["plant", "perturbation"])
    " (did you mean 'perturbation'?)"
    >>> did_you_mean("n", ["log", "linear", "num"])
    " (did you mean 'num'?)"
    >>> did_you_mean("q", ["Q", "R"])
    " (did you mean 'Q'?)"
    >>> did_you_mean("zzz", ["Q", "R"])
    ''
    """
    best = closest(word, choices)
    return f" (did you mean {best!r}?)" if best is not None else ""


def closest(word: str, choices):
    """The choice closest to ``word``, or None.

    A choice equal but for case wins; otherwise :func:`difflib.get_close_matches` with a
    similarity cutoff of 0.5, so a key cut short (``n`` for ``num``) is found too.

    Parameters
    ----------
    word : str
        The unknown key or keyword.
    choices : iterable of str
        The known ones.

    Returns
    -------
    str or None

    Examples
    --------
    >>> closest("nu_X", ["nu_x", "nu_y"]), closest("zzz", ["nu_x"])
    ('nu_x', None)
    """
    choices = [c for c in choices if isinstance(c, str)]
    word = str(word)
    same = [c for c in choices if c.lower() == word.lower()]
    close = same or difflib.get_close_matches(word, choices, n=1, cutoff=0.5)
    return close[0] if close else None


class BooleanInput:
    """Stands for a boolean given where the schema expects a number (never validates).

    pydantic would read ``true`` (and YAML 1.1's ``yes``/``on``) as 1 in a number field;
    :class:`Strict` puts this marker in its place, so the field fails with its own key and
    :func:`ocmsweep.config.spec.parse_config` says "expected a number, got a boolean".

    Parameters
    ----------
    value : bool
        The boolean given.
    """

    def __init__(self, value: bool):
        self.value = value

    def __repr__(self) -> str:
        return repr(self.value)


class Strict(BaseModel):
    """Base of every config model: unknown keys are errors; booleans are not numbers.

    Examples
    --------
    >>> from pydantic import ValidationError
    >>> class M(Strict):
    ...     x: list[float]
    ...     flag: bool = False
    >>> M(x=[1.0], flag=True).flag
    True
    >>> try:
    ...     M(x=[True, 2.0])
    ... except ValidationError as exc:
    ...     print(exc.errors()[0]["loc"], type(exc.errors()[0]["input"]).__name__)
    ('x', 0) BooleanInput
    """

    model_config = ConfigDict(extra="forbid")

    #: Keys this section had under an older name: ``{old: message}``, the error an old key
    #: gets (``"renamed to 'new' ..."``).
    renamed_keys: ClassVar[dict[str, str]] = {}

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data):
        """An unknown key is an error naming it, with the closest known key (did you mean)."""
        if not isinstance(data, dict):
            return data
        for key in data:
            if key in cls.model_fields:
                continue
            if key in cls.renamed_keys:
                raise PydanticCustomError("renamed_key", cls.renamed_keys[key], {"key": key})
            # a key of this section, or of a section below put up here (the closer wins)
            nested = cls._nested_keys()
            here = {n: n for n in cls.model_fields}
            best = closest(key, list(here) + sorted(set(nested.values()), key=str))
            paths = [p for p, leaf in {**here, **nested}.items() if leaf == best]
            hint = f" (did you mean {min(paths, key=len)!r}?)" if best is not None else ""
            raise PydanticCustomError("unknown_key", "unknown key{hint}",
                                      {"key": key, "hint": hint})
        return data

    @classmethod
    def _nested_keys(cls) -> dict:
        """``{"plant.perturbation": ..., }``: the keys one and two sections further down, so
        a key put at the wrong level is pointed to its place."""
        out = {}
        for name, field in cls.model_fields.items():
            for sub in _strict_models(field.annotation):
                for inner, f in sub.model_fields.items():
                    out[f"{name}.{inner}"] = inner
                    for sub2 in _strict_models(f.annotation):
                        out.update({f"{name}.{inner}.{k}": k for k in sub2.model_fields})
        return out

    @model_validator(mode="before")
    @classmethod
    def _no_boolean_numbers(cls, data):
        if not isinstance(data, dict):
            return data
        out = None
        for name, value in data.items():
            field = cls.model_fields.get(name) if isinstance(name, str) else None
            if field is None or not _has_bool(value) or _accepts_bool(field.annotation, value):
                continue
            out = dict(data) if out is None else out
            out[name] = _mark_bools(value)
        return data if out is None else out


def _strict_models(ann) -> list:
    """The :class:`Strict` models inside an annotation (``Optional[X]``, ``list[X]``, ...)."""
    if isinstance(ann, type) and issubclass(ann, Strict):
        return [ann]
    return [m for a in typing.get_args(ann) for m in _strict_models(a)]


def _has_bool(v) -> bool:
    if isinstance(v, bool):
        return True
    if isinstance(v, dict):
        return any(_has_bool(x) for x in v.values())
    return isinstance(v, (list, tuple)) and any(_has_bool(x) for x in v)


def _mark_bools(v):
    if isinstance(v, bool):
        return BooleanInput(v)
    if isinstance(v, dict):
        return {k: _mark_bools(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_mark_bools(x) for x in v]
    return v


def _accepts_bool(ann, value) -> bool:
    """Whether ``value`` (holding a bool) fits an arm of ``ann`` that admits booleans."""
    if ann is Any or ann is object or isinstance(ann, (str, typing.ForwardRef)):
        return True                              # unresolved names: the nested model checks
    if ann is bool:
        return isinstance(value, bool)
    origin, args = typing.get_origin(ann), typing.get_args(ann)
    if origin is typing.Annotated:
        return _accepts_bool(args[0], value)
    if origin is Union or str(origin) == "<class 'types.UnionType'>":
        return any(_accepts_bool(a, value) for a in args)
    if origin is Literal:
        return isinstance(value, bool) and any(a is value for a in args)
    if origin in (list, tuple, set, frozenset) or (
            origin is not None and getattr(origin, "__name__", "") in ("Sequence",)):
        if not isinstance(value, (list, tuple)):
            return False
        if origin is tuple and args and args[-1] is not Ellipsis:
            return len(args) == len(value) and all(
                not _has_bool(x) or _accepts_bool(a, x) for a, x in zip(args, value))
        elem = args[0] if args else Any
        return all(not _has_bool(x) or _accepts_bool(elem, x) for x in value)
    if origin is dict:
        if not isinstance(value, dict):
            return False
        vt = args[1] if len(args) == 2 else Any
        return all(not _has_bool(x) or _accepts_bool(vt, x) for x in value.values())
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return isinstance(value, dict)           # the nested model checks its own fields
    return isinstance(value, dict)               # unknown container types: not ours to judge


def _one_value_as_list(value):
    """A single number where a list is expected is the one-entry list (a one-point axis)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [value]
    return value


#: Validator of an axis or list annotation: ``nu_x: 1.0`` (YAML) or ``nu_x=1.0`` (API) is
#: ``[1.0]``, ``x0: 1.0`` of a one-state model ``[1.0]``.  Used as
#: ``Annotated[Union[RangeAxis, list[float]], one_value_list]``.
one_value_list = BeforeValidator(_one_value_as_list)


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
