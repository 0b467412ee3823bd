"""Resolve a model section of the config to a :class:`~ocmsweep.models.files.NamedModel`.

A model is given inline (``A``, ``B``, ``C``, ``D``), from a file (``file:`` with variable
names, channel names, trim selection from a family) or generated (``builtin: gtm_like`` — the
aeroservoelastic transport of ``ocmsweep.models.ase.aircraft`` — or ``builtin: wing``, a clamped
wing of ``ocmsweep.models.ase.wing``).  Named channel groups and a channel selection apply to
all three.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .linear_model import LinearModel
from .files import NamedModel, load_model, resolve_groups, select_trim

__all__ = ["build_named_model", "build_wing", "select_channels", "names_to_mask"]


def build_named_model(spec, *, base_dir: Path, key: str) -> NamedModel:
    """Build the model described by a validated ``ModelSpec``-like object.

    Parameters
    ----------
    spec : ocmsweep.config.spec.ModelSpec
    base_dir : Path
        Directory that relative ``file`` paths are relative to (the config's).
    key : str
        ``"model"`` or ``"plant"`` (prefix of error keys).
    """
    if spec.file is not None or spec.family is not None:
        if spec.file is not None:
            family = load_model(_path(spec.file, base_dir), variables=spec.variables,
                                names=spec.names, trim_variables=tuple(spec.trim_variables),
                                key=f"{key}.file")
        else:
            family = []
            for i, member in enumerate(spec.family):
                got = load_model(_path(member.file, base_dir), variables=spec.variables,
                                 names=spec.names, key=f"{key}.family.{i}.file")
                if len(got) != 1:
                    raise ConfigError("each family file must hold one model",
                                      key=f"{key}.family.{i}.file")
                g = got[0]
                family.append(NamedModel(model=g.model, state_names=g.state_names,
                                         input_names=g.input_names, output_names=g.output_names,
                                         trim=dict(member.trim)))
            if len({tuple(sorted(m.trim)) for m in family}) != 1:
                raise ConfigError("every family member must give the same trim parameters",
                                  key=f"{key}.family")
        if spec.interpolate and not spec.consistent_basis:
            raise ConfigError("interpolating between trim points needs consistent_basis: true "
                              "(all family members in the same state basis)",
                              key=f"{key}.interpolate")
        named = select_trim(family, dict(spec.trim), interpolate=spec.interpolate,
                            key=f"{key}.trim")
    elif spec.builtin is not None:
        try:
            named = _builtin(spec, key)
        except ConfigError as exc:
            raise ConfigError(exc.message, key=_builtin_key(exc.key, key)) from None
        except (TypeError, ValueError, AttributeError, KeyError, IndexError,
                ArithmeticError) as exc:     # a parameter of a type the generator cannot use
            why = (str(exc).splitlines() or [type(exc).__name__])[0]
            raise ConfigError(f"the {spec.builtin} generator cannot use these parameters "
                              f"({type(exc).__name__}: {why})", key=f"{key}.parameters") from None
    else:
        model = LinearModel.from_matrices(spec.A, spec.B, spec.C, spec.D, key=key)
        named = NamedModel(model=model, state_names=_opt(spec.state_names),
                           input_names=_opt(spec.input_names), output_names=_opt(spec.output_names))
    if spec.groups:
        named = NamedModel(model=named.model, state_names=named.state_names,
                           input_names=named.input_names, output_names=named.output_names,
                           groups=resolve_groups(named, spec.groups, key=f"{key}.groups"),
                           trim=named.trim)
    return named


def select_channels(named: NamedModel, channels: dict, *, key: str = "channels") -> NamedModel:
    """Keep only the inputs/outputs named in ``channels`` (names, group names or indices).

    The states (and ``A``) are unchanged; ``B``, ``C``, ``D`` keep the selected columns and
    rows, in ascending channel order (duplicates removed), with the channel names subset
    accordingly.  Groups and trim are carried over unchanged (group indices still refer to
    the full model).

    Parameters
    ----------
    named : NamedModel
        The model to cut down.
    channels : dict
        ``{"inputs": [...], "outputs": [...]}``; each list holds 0-based indices, channel
        names or names of the model's ``groups``; a missing kind keeps all its channels.
    key : str, optional
        Config key prefix of the errors (default ``"channels"``; an error names
        ``channels.inputs`` or ``channels.outputs``).

    Returns
    -------
    NamedModel

    Raises
    ------
    ConfigError
        An index out of range or a name that is neither a channel nor a group.

    Examples
    --------
    >>> import numpy as np
    >>> from ocmsweep.models.files import NamedModel
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> from ocmsweep.models.sources import select_channels
    >>> nm = NamedModel(model=LinearModel.from_matrices(-np.eye(3), np.eye(3)[:, :2],
    ...                                                 np.eye(3)),
    ...                 input_names=("elevator", "flap1"),
    ...                 output_names=("gamma", "a_fwd", "a_aft"),
    ...                 groups={"outputs": {"accel": [1, 2]}})
    >>> sub = select_channels(nm, {"inputs": ["flap1"], "outputs": ["accel"]})
    >>> sub.input_names, sub.output_names, sub.model.B.shape
    (('flap1',), ('a_fwd', 'a_aft'), (3, 1))
    >>> select_channels(nm, {"inputs": [4]})
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: channels.inputs: index 4 out of range 0..1
    """
    model = named.model
    sel = {}
    for kind, names, size in (("inputs", named.input_names, model.n_inputs),
                              ("outputs", named.output_names, model.n_outputs)):
        wanted = channels.get(kind)
        sel[kind] = list(range(size)) if wanted is None else _indices(named, kind, wanted, names,
                                                                        size, f"{key}.{kind}")
    i, o = sel["inputs"], sel["outputs"]
    sub = LinearModel(model.A, model.B[:, i], model.C[o], model.D[np.ix_(o, i)])
    pick = lambda names, idx: None if names is None else tuple(names[j] for j in idx)  # noqa: E731
    return NamedModel(model=sub, state_names=named.state_names, input_names=pick(named.input_names, i),
                      output_names=pick(named.output_names, o), groups=named.groups, trim=named.trim)


def names_to_mask(named: NamedModel, members: list, *, key: str) -> np.ndarray:
    """0/1 diagonal of ``G_x`` (Eq. 50) from state names, state-group names or indices.

    ``G_x`` has ones where the learning rate ``Gamma_x`` is non-zero (the adapting states,
    e.g. ``x_int`` and the elastic positions in Section V.B) and zeros elsewhere.

    Parameters
    ----------
    named : NamedModel
        The model whose state names and state groups the members refer to.
    members : list
        0-based state indices, state names, or names of ``named.groups["states"]``.
    key : str
        Config key of the errors (e.g. ``"design.adapt_mask"``).

    Returns
    -------
    numpy.ndarray, shape (n_states,)
        1.0 at the selected states, 0.0 elsewhere.

    Raises
    ------
    ConfigError
        An index out of range or a name that is neither a state nor a state group.

    Examples
    --------
    >>> import numpy as np
    >>> from ocmsweep.models.files import NamedModel
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> from ocmsweep.models.sources import names_to_mask
    >>> nm = NamedModel(model=LinearModel.from_matrices(-np.eye(4), np.ones((4, 1)),
    ...                                                 np.eye(4)),
    ...                 state_names=("alpha", "q", "eta1", "eta2"),
    ...                 groups={"states": {"elastic_positions": [2, 3]}})
    >>> names_to_mask(nm, ["elastic_positions"], key="design.adapt_mask")
    array([0., 0., 1., 1.])
    >>> names_to_mask(nm, [0, "q"], key="design.adapt_mask")
    array([1., 1., 0., 0.])
    >>> names_to_mask(nm, ["eta9"], key="design.adapt_mask")
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: design.adapt_mask: 'eta9' is neither a state name nor a group of the model
    """
    idx = _indices(named, "states", members, named.state_names, named.model.n_states, key)
    mask = np.zeros(named.model.n_states)
    mask[idx] = 1.0
    return mask


def _indices(named, kind, wanted, names, size, key):
    groups = named.groups.get(kind, {})
    out = []
    for w in wanted:
        if isinstance(w, int) and not isinstance(w, bool):
            if not 0 <= w < size:
                raise ConfigError(f"index {w} out of range 0..{size - 1}", key=key)
            out.append(w)
        elif w in groups:
            out.extend(groups[w])
        elif names is not None and w in names:
            out.append(names.index(w))
        else:
            raise ConfigError(f"{w!r} is neither a {kind[:-1]} name nor a group of the model",
                              key=key)
    return sorted(set(out))


def build_wing(wing_args: dict, *, key: str = "model.parameters.wing"):
    """A :class:`~ocmsweep.models.ase.wing.Wing` from config parameters.

    ``{preset: goland, <overrides>}``; uniform properties (``span``, ``chord``, ``ea_fraction``,
    ``cg_fraction``, ``EI``, ``GJ``, ``mass``, ``I_alpha``); or tapered stations
    ``{stations: {y, EI, GJ, mass, I_alpha, x_cg}, chord, ea_fraction}`` (lists per station,
    scalars broadcast; SI units).

    Parameters
    ----------
    wing_args : dict
        One of the three forms above, SI units: lengths [m], EI and GJ [N m^2], mass
        [kg/m], I_alpha [kg m] (about the elastic axis), EA and c.g. as chord fractions
        from the leading edge [-].  The uniform and tapered forms also accept the optional
        arguments of :func:`~ocmsweep.models.ase.wing.uniform_wing` /
        :meth:`~ocmsweep.models.ase.wing.Wing.from_stations` (``structural_damping``;
        ``flaps`` and, tapered, ``point_masses`` as :class:`~ocmsweep.models.ase.wing.Flap`
        / :class:`~ocmsweep.models.ase.beam.PointMass` objects: mappings are not
        converted); ``x_cg`` of the stations defaults to 0.  Not modified.
    key : str, optional
        Config key prefix of the errors (default ``"model.parameters.wing"``).

    Returns
    -------
    ocmsweep.models.ase.wing.Wing

    Raises
    ------
    ConfigError
        Unknown preset (``{key}.preset``), missing station properties or unknown ones
        (``{key}.stations``), missing or unknown arguments (``{key}``), and the value errors
        of the wing builders.  With ``preset: goland`` the overrides are checked by
        :func:`~ocmsweep.models.ase.wing.goland_wing` with its own prefix ``model.wing``
        (``build_named_model`` maps it back to the config key).

    Examples
    --------
    >>> from ocmsweep.models.sources import build_wing
    >>> build_wing({"preset": "goland", "structural_damping": 0.02}).structural_damping
    0.02
    >>> w = build_wing({"span": 5.0, "chord": 1.5, "ea_fraction": 0.35, "cg_fraction": 0.40,
    ...                 "EI": 1e6, "GJ": 2e5, "mass": 20.0, "I_alpha": 3.0})
    >>> w.beam.x_cg.round(6).tolist()                # (0.40 - 0.35) * 1.5 m
    [0.075, 0.075]
    >>> w = build_wing({"stations": {"y": [0, 5], "EI": [2e6, 5e5], "GJ": [4e5, 1e5],
    ...                              "mass": [30, 15], "I_alpha": [6, 2]},
    ...                 "chord": [2.0, 1.0], "ea_fraction": 0.35})
    >>> w.chord.tolist(), w.beam.x_cg.tolist()
    ([2.0, 1.0], [0.0, 0.0])
    >>> build_wing({"preset": "naca"})
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: model.parameters.wing.preset: unknown preset 'naca' (known: goland)
    """
    from .ase.beam import BeamProperties, PointMass
    from .ase.wing import Flap, Wing, goland_wing, uniform_wing
    args = dict(wing_args)
    for name, cls in (("flaps", Flap), ("point_masses", PointMass)):
        if name in args:                         # YAML mappings -> Flap / PointMass
            args[name] = _records(args[name], cls, f"{key}.{name}")
    if args.get("preset") == "goland":
        args.pop("preset")
        try:
            return goland_wing(key=key, **args)
        except TypeError as exc:
            raise ConfigError(f"goland wing: {exc}".replace("uniform_wing() ", ""),
                              key=key) from None
    if "preset" in args:
        raise ConfigError(f"unknown preset {args['preset']!r} (known: goland)", key=f"{key}.preset")
    if "stations" in args:
        st = dict(args.pop("stations"))
        try:
            beam = BeamProperties.from_stations(st.pop("y"), st.pop("EI"), st.pop("GJ"), st.pop("mass"),
                                                st.pop("I_alpha"), st.pop("x_cg", 0.0), key=key)
        except KeyError as exc:
            raise ConfigError(f"stations need {exc.args[0]}", key=f"{key}.stations") from None
        if st:
            raise ConfigError(f"unknown station properties {sorted(st)}", key=f"{key}.stations")
        try:
            return Wing.from_stations(beam, args.pop("chord"), args.pop("ea_fraction"), key=key, **args)
        except KeyError as exc:
            raise ConfigError(f"a tapered wing needs {exc.args[0]}", key=key) from None
        except TypeError as exc:
            raise ConfigError(str(exc), key=key) from None
    try:
        return uniform_wing(**args, key=key)
    except TypeError as exc:
        raise ConfigError(f"uniform wing: {exc}".replace("uniform_wing() ", ""), key=key) from None


def _records(items, cls, key):
    """A YAML list of mappings as a tuple of ``cls`` (dataclass) instances; instances pass."""
    import dataclasses
    if isinstance(items, (str, bytes)) or not hasattr(items, "__iter__") \
            or isinstance(items, dict):
        raise ConfigError(f"must be a list of {cls.__name__} mappings", key=key)
    names = [f.name for f in dataclasses.fields(cls)]
    out = []
    for i, item in enumerate(items):
        if isinstance(item, cls):
            out.append(item)
            continue
        if not isinstance(item, dict):
            raise ConfigError(f"must be a mapping with keys {names}", key=f"{key}[{i}]")
        unknown = sorted(set(item) - set(names))
        if unknown:
            raise ConfigError(f"unknown keys {unknown} (known: {names})", key=f"{key}[{i}]")
        try:
            vals = {k: float(v) for k, v in item.items()}
            out.append(cls(**vals))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{exc}".replace("__init__() ", ""), key=f"{key}[{i}]") from None
    return tuple(out)


def _builtin(spec, key):
    from .ase.aircraft import gtm_like
    from .ase.wing import wing_model
    p = dict(spec.parameters)
    if spec.builtin == "gtm_like":
        allowed = {"mach", "altitude_ft", "fuel_fraction", "n_modes", "calibration"}
        _only(p, allowed, key)
        ac = gtm_like(**p)
        return NamedModel(model=ac.model, state_names=tuple(ac.state_names),
                          input_names=tuple(ac.input_names), output_names=tuple(ac.output_names),
                          groups=_gtm_groups(ac), trim={"mach": ac.trim.mach,
                                                        "altitude_ft": ac.trim.altitude_ft,
                                                        "fuel_fraction": ac.trim.fuel_fraction})
    # builtin: wing
    wing_args = p.pop("wing", {"preset": "goland"})
    if not isinstance(wing_args, dict):
        raise ConfigError(f"must be a mapping ({{preset: goland}} or the wing's properties), got "
                          f"{type(wing_args).__name__}", key=f"{key}.parameters.wing")
    wing_args = dict(wing_args)
    flow = {k: p.pop(k) for k in ("speed", "density", "mach") if k in p}
    n_modes = p.pop("n_modes", 4)
    _only(p, set(), key)
    if "speed" not in flow or "density" not in flow:
        raise ConfigError("builtin wing needs parameters.speed [m/s] and parameters.density "
                          "[kg/m^3]", key=f"{key}.parameters")
    wing = build_wing(wing_args, key=f"{key}.parameters.wing")
    wm = wing_model(wing, flow["speed"], flow["density"], flow.get("mach", 0.0), n_modes=n_modes)
    return NamedModel(model=wm.model, state_names=tuple(wm.state_names),
                      input_names=tuple(wm.input_names), output_names=tuple(wm.output_names))


def _path(name, base_dir):
    p = Path(name)
    return p if p.is_absolute() else base_dir / p


def _builtin_key(inner, key):
    """Map the generators' own keys (``model.gtm.x``, ``model.wing.x``) to config keys."""
    if not inner:
        return f"{key}.parameters"
    for prefix in ("model.gtm", "model.wing"):
        if inner.startswith(prefix):
            rest = inner[len(prefix):].lstrip(".")
            if prefix == "model.wing" and rest not in ("speed", "density", "mach", "n_modes", ""):
                return f"{key}.parameters.wing.{rest}"
            return f"{key}.parameters" + (f".{rest}" if rest else "")
    return inner


def _gtm_groups(ac):
    names = list(ac.state_names)
    n = ac.n_modes
    return {"states": {"rigid": [0, 1, 2], "elastic_positions": list(range(3, 3 + n)),
                       "elastic_rates": list(range(3 + n, 3 + 2 * n)),
                       "aero_lags": list(range(3 + 2 * n, len(names)))},
            "inputs": {"elevator": [0], "flaps": list(range(1, len(ac.input_names)))},
            "outputs": {"gamma": [0], "accel": list(range(1, len(ac.output_names)))}}


def _only(p, allowed, key):
    extra = set(p) - allowed
    if extra:
        raise ConfigError(f"unknown parameter(s) {sorted(extra)}"
                          + (f"; allowed: {sorted(allowed)}" if allowed else ""), key=f"{key}.parameters")


def _opt(v):
    return None if v is None else tuple(v)
