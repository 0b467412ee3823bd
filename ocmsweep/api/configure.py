"""Keyword arguments of the public API → the validated :class:`~ocmsweep.config.Config`.

Every API function builds the same config a YAML file would give (inline matrices for
python-control / :class:`~ocmsweep.models.LinearModel` / tuple models, ``builtin:`` for the
generators of :mod:`ocmsweep.models`) and runs the same sweep the CLI runs, so results are
identical and bad input raises the same :class:`~ocmsweep.errors.ConfigError` with the YAML
key path (``design.lqr.Q: ...``).
"""

from __future__ import annotations

import functools
import inspect
import os
from typing import Any, Optional

import numpy as np

from ..config.base import did_you_mean
from ..config.spec import Config, load_config, parse_config
from ..errors import ConfigError
from ..models.builtin import BuiltinModel
from ..models.linear_model import as_linear_model

__all__ = ["CONFIG_FORMS", "coerce_config", "as_config", "build_config", "design_section",
           "model_section", "to_plain", "suggest_keywords"]

#: The forms of a whole config (vs. a model) as an API function's first argument.
CONFIG_FORMS = (Config, str, os.PathLike, dict)


def coerce_config(source, *, name: str, given: dict, **build: Any) -> Config:
    """The validated config of any first argument of a public function (the one coercion).

    A config form (:class:`Config`, a YAML path, a config mapping) is used as it is; a
    model form (python-control ``StateSpace``, :class:`~ocmsweep.models.LinearModel`,
    ``(A, B, C[, D])`` tuple, a generator of :mod:`ocmsweep.models`) is completed by
    :func:`build_config` with ``build`` into the config the YAML would give.

    Parameters
    ----------
    source : model or config form
        First positional argument of an API function.
    name : str
        ``name`` of a config built from a model.
    given : dict
        The function's model/design keyword arguments as given (``None`` = not given);
        with a config form they must all be ``None``.
    **build
        Keyword arguments of :func:`build_config` (``plant``, ``perturbation``, ``design``,
        ``sweep`` and further sections) for a model form.

    Returns
    -------
    Config

    Raises
    ------
    TypeError
        When a config form is combined with model or design keyword arguments.
    ConfigError
        For an invalid config or model, with its key path.

    Examples
    --------
    >>> import control as ct
    >>> tup = ([[-1.0]], [[1.0]], [[1.0]])
    >>> a = coerce_config(tup, name="toy", given={})
    >>> b = coerce_config(ct.ss(*tup, 0), name="toy", given={})
    >>> c = coerce_config(a.model_dump(), name="ignored", given={})
    >>> a.model.A == b.model.A == c.model.A == [[-1.0]]
    True
    """
    cfg = as_config(source, given)
    if cfg is not None:
        return cfg
    return build_config(name=name, model=source, **build)


def as_config(source, given: dict) -> Optional[Config]:
    """The config when ``source`` is a config form (Config, YAML path, mapping), else ``None``.

    Parameters
    ----------
    source : Config, str, Path, dict or model
        First positional argument of an API function; a dict is a whole config mapping
        (what the YAML file would load to; relative paths resolve against the working
        directory).
    given : dict
        The function's model/design keyword arguments; with a config they must all be
        ``None`` (the config already says everything).

    Returns
    -------
    Config or None

    Raises
    ------
    TypeError
        When a config is combined with model or design keyword arguments.
    ConfigError
        For an unreadable or invalid YAML file.

    Examples
    --------
    >>> as_config(([[-1.0]], [[1.0]], [[1.0]]), {}) is None
    True
    """
    if isinstance(source, (str, os.PathLike)):
        cfg = load_config(source)
    elif isinstance(source, Config):
        cfg = source
    elif isinstance(source, dict):
        cfg = parse_config({k: to_plain(v, str(k)) for k, v in source.items()})
    else:
        return None
    extra = sorted(k for k, v in given.items() if v is not None)
    if extra:
        raise TypeError(f"a config already defines the problem; do not also pass {extra} "
                        "(edit the config, e.g. cfg.model_copy(update=...), instead)")
    return cfg


def build_config(*, name: str, model, plant=None, perturbation: Optional[dict] = None,
                 design: Optional[dict] = None, sweep: Optional[dict] = None,
                 **sections: Any) -> Config:
    """Build and validate a config from Python objects.

    Parameters
    ----------
    name : str
        ``name`` of the config (used in file names and HDF5 titles).
    model : LinearModel, control.StateSpace, tuple or BuiltinModel
        The controller's model ``(A_c, B_c, C_c, D_c)``.
    plant : same forms as ``model``, optional
        The true plant ``(A_p, B_p, C_p, D_p)``; default: the model.
    perturbation : dict, optional
        ``plant.perturbation`` (``delta_A`` … ``delta_D``), applied to the plant.
    design : dict, optional
        The ``design`` section (``lqr``, ``kalman``, ``lyapunov_Q``, ...).
    sweep : dict, optional
        The ``sweep`` section (axes as lists, arrays or ``{log: [lo, hi], num: N}``).
    **sections
        Further top-level sections (``norm``, ``lyapunov``, ``delay``, ``flutter``,
        ``simulation``, ``channels``, ...); ``None`` values are left out.

    Returns
    -------
    Config
        Relative file paths resolve against the working directory.

    Raises
    ------
    ConfigError
        With the YAML key path of the first problem.

    Examples
    --------
    >>> cfg = build_config(name="toy", model=([[-1.0]], [[1.0]], [[1.0]]),
    ...                    sweep={"nu_x": [0.1, 1.0]})
    >>> cfg.design.lqr.Q
    'identity'
    """
    data: dict[str, Any] = {"name": name, "model": model_section(model, key="model")}
    plant_data = {} if plant is None else model_section(plant, key="plant")
    if perturbation is not None:
        plant_data["perturbation"] = to_plain(perturbation, "plant.perturbation")
    if plant_data:
        data["plant"] = plant_data
    if design:
        data["design"] = to_plain(design, "design")
    if sweep:
        data["sweep"] = to_plain(sweep, "sweep")
    data.update({k: to_plain(v, k) for k, v in sections.items() if v is not None})
    return parse_config(data)


def design_section(*, lqr=None, kalman=None, lyapunov_Q=None, reference_A=None,
                   adapt_y: Optional[bool] = None, adapt_mask=None) -> dict:
    """The ``design`` section from the API's design keywords (``None`` = schema default).

    Parameters
    ----------
    lqr : dict, optional
        ``{"Q": ..., "R": ...}`` LQR weights (default identity).
    kalman : dict, optional
        ``{"Q": ..., "R": ..., "rho": ...}`` Kalman weights and LTR ``rho`` (Eq. 31).
    lyapunov_Q : array_like or str, optional
        ``Q`` of the reference-model Lyapunov equation (default identity).
    reference_A : array_like, optional
        Explicit Hurwitz reference model ``A_ref`` (default ``A_c + B_c K_lqr``, Eq. 4).
    adapt_y : bool, optional
        ``False`` drops the ``K_y`` term (Eq. 50).
    adapt_mask : list, optional
        Diagonal of ``G_x`` (0/1 or state names, Eq. 50).

    Returns
    -------
    dict

    Examples
    --------
    >>> design_section(kalman={"rho": 1e-4}, adapt_y=False)
    {'kalman': {'rho': 0.0001}, 'adapt_y': False}
    """
    items = (("lqr", lqr), ("kalman", kalman), ("lyapunov_Q", lyapunov_Q),
             ("reference_A", reference_A), ("adapt_y", adapt_y), ("adapt_mask", adapt_mask))
    return {k: to_plain(v, f"design.{k}") for k, v in items if v is not None}


def model_section(model, *, key: str = "model") -> dict:
    """The ``model`` (or ``plant``) section for a model object.

    Parameters
    ----------
    model : LinearModel, control.StateSpace, tuple or BuiltinModel
        Inline matrices are written for the first three, ``builtin:`` for the last.
    key : str
        Config key used in error messages (``model`` or ``plant``).

    Returns
    -------
    dict

    Raises
    ------
    ConfigError
        For an object that is not a model.

    Examples
    --------
    >>> model_section(([[-1.0]], [[2.0]], [[1.0]]))
    {'A': [[-1.0]], 'B': [[2.0]], 'C': [[1.0]], 'D': [[0.0]]}
    """
    if isinstance(model, BuiltinModel):
        return model.to_config()
    if isinstance(model, CONFIG_FORMS):
        raise ConfigError("expected a model here, got a config", key=key)
    mats = (list(model) if isinstance(model, (tuple, list))
            else [getattr(model, k, None) for k in "ABCD"])
    for name, mat in zip("ABCD", mats):
        if mat is not None:
            _refuse_complex(np.asarray(mat) if not np.isscalar(mat) else np.asarray([mat]),
                            f"{key}.{name}")
    m = as_linear_model(model, key=key)
    section = {k: getattr(m, k).tolist() for k in "ABCD"}
    for k in ("state_names", "input_names", "output_names"):    # python-control's names
        if getattr(m, k) is not None:
            section[k] = list(getattr(m, k))
    return section


def to_plain(value, key: str = "value"):
    """Numpy arrays and scalars (nested in dicts/lists) as plain Python lists and numbers.

    Complex numbers are refused (numpy would drop the imaginary part with only a
    ``ComplexWarning`` when the schema reads them as floats).

    Parameters
    ----------
    value : object
        Anything YAML-like, possibly holding numpy arrays or scalars.
    key : str
        Config path of ``value`` (error messages).

    Returns
    -------
    object
        The same structure with ``ndarray → list`` and ``numpy scalar → float/int/bool``.

    Raises
    ------
    ConfigError
        For a complex number or array, naming its key path.

    Examples
    --------
    >>> to_plain({"nu_x": np.array([1.0, 2.0]), "rho": [None, np.float64(1.0)]})
    {'nu_x': [1.0, 2.0], 'rho': [None, 1.0]}
    >>> to_plain({"nu_x": np.array([1.0, 2.0j])}, key="sweep")
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: sweep.nu_x: must be real numbers, got complex128 values
    """
    if isinstance(value, dict):
        return {k: to_plain(v, f"{key}.{k}") for k, v in value.items()}
    if isinstance(value, (np.ndarray, np.generic, complex)):
        _refuse_complex(value, key)
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            return [to_plain(v, f"{key}.{i}") for i, v in enumerate(value.tolist())]
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [to_plain(v, f"{key}.{i}") for i, v in enumerate(value)]
    if isinstance(value, np.generic):
        return value.item()
    return value


def suggest_keywords(func):
    """Decorate a public function: an unknown keyword is a ``TypeError`` with "did you mean".

    Python's own message names the keyword only; this one also suggests the closest
    keyword of the signature (:func:`did_you_mean`).

    Parameters
    ----------
    func : callable
        A function whose keywords are all declared (no ``**kwargs``).

    Returns
    -------
    callable
        The same function (signature, docstring), checking its keywords first.

    Examples
    --------
    >>> @suggest_keywords
    ... def region(model, *, nu_x=None, nu_y=None):
    ...     return nu_x
    >>> region(1, nu_X=2.0)
    Traceback (most recent call last):
    ...
    TypeError: region() got an unexpected keyword argument 'nu_X' (did you mean 'nu_x'?)
    """
    names = [n for n, p in inspect.signature(func).parameters.items()
             if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]

    @functools.wraps(func)
    def checked(*args, **kwargs):
        for key in kwargs:
            if key not in names:
                raise TypeError(f"{func.__name__}() got an unexpected keyword argument "
                                f"{key!r}{did_you_mean(key, names)}")
        return func(*args, **kwargs)

    return checked


def _refuse_complex(value, key: str) -> None:
    dtype = getattr(value, "dtype", None)
    if isinstance(value, complex) or (dtype is not None and dtype.kind == "c"):
        what = dtype.name if dtype is not None else "complex"
        raise ConfigError(f"must be real numbers, got {what} values", key=key)
