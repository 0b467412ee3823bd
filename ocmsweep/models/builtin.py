"""Built-in model generators as the public API names them: ``wing(...)``, ``gtm_like(...)``.

Each returns a :class:`BuiltinModel`, the description a config's ``model`` section holds
(``builtin: wing`` with ``parameters``), so an API call builds exactly the config a YAML file
would.  The generator's parameters are checked at once (a bad wing fails here, with the
config key ``model.parameters.wing.<name>``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Optional

from ..errors import ConfigError

__all__ = ["BuiltinModel", "wing", "gtm_like"]

_WING_PROPERTIES = ("span", "chord", "ea_fraction", "cg_fraction", "EI", "GJ", "mass", "I_alpha")


@dataclass(frozen=True)
class BuiltinModel:
    """A built-in model generator and its parameters (a config's ``model`` section).

    Attributes
    ----------
    builtin : {"wing", "gtm_like"}
        Generator name (``model.builtin``).
    parameters : dict
        ``model.parameters`` (plain numbers and mappings, as in YAML).

    Examples
    --------
    >>> from ocmsweep import models
    >>> w = models.wing(preset="goland")
    >>> w.to_config()
    {'builtin': 'wing', 'parameters': {'wing': {'preset': 'goland'}}}
    """

    builtin: Literal["wing", "gtm_like"]
    parameters: dict = field(default_factory=dict)

    def to_config(self) -> dict:
        """The ``model`` section of a config (a plain dict).

        Returns
        -------
        dict
            ``{"builtin": ..., "parameters": {...}}``.

        Examples
        --------
        >>> from ocmsweep import models
        >>> models.gtm_like(mach=0.8).to_config()["parameters"]
        {'mach': 0.8}
        """
        return {"builtin": self.builtin, "parameters": _plain(self.parameters)}


def wing(preset: Optional[str] = None, *, span: Optional[float] = None,
         chord: Optional[float] = None, ea_fraction: Optional[float] = None,
         cg_fraction: Optional[float] = None, EI: Optional[float] = None,
         GJ: Optional[float] = None, mass: Optional[float] = None,
         I_alpha: Optional[float] = None, n_modes: Optional[int] = None,
         speed: Optional[float] = None, density: Optional[float] = None,
         mach: Optional[float] = None) -> BuiltinModel:
    """A clamped uniform wing (``builtin: wing``), e.g. the Goland wing.

    Parameters
    ----------
    preset : {"goland"}, optional
        Start from a preset; the properties below then override its values.  Without a
        preset all eight properties are required.
    span : float, optional
        Semi-span [m].
    chord : float, optional
        Chord [m].
    ea_fraction : float, optional
        Elastic axis as a fraction of the chord from the leading edge.
    cg_fraction : float, optional
        Centre of gravity as a fraction of the chord from the leading edge.
    EI : float, optional
        Bending stiffness [N m^2].
    GJ : float, optional
        Torsional stiffness [N m^2].
    mass : float, optional
        Mass per unit span [kg/m].
    I_alpha : float, optional
        Pitch inertia per unit span about the elastic axis [kg m].
    n_modes : int, optional
        Structural modes kept (schema default 4).
    speed : float, optional
        Airspeed [m/s] of the state-space model (not needed by :func:`ocmsweep.flutter`).
    density : float, optional
        Air density [kg/m^3] of the state-space model.
    mach : float, optional
        Mach number for the Prandtl-Glauert factor (default 0).

    Returns
    -------
    BuiltinModel

    Raises
    ------
    ConfigError
        For an unknown preset, missing or bad properties (``model.parameters.wing.<name>``).

    Examples
    --------
    >>> from ocmsweep import models
    >>> models.wing(preset="goland", GJ=1.2e6).parameters
    {'wing': {'preset': 'goland', 'GJ': 1200000.0}}
    """
    props = {"span": span, "chord": chord, "ea_fraction": ea_fraction,
             "cg_fraction": cg_fraction, "EI": EI, "GJ": GJ, "mass": mass, "I_alpha": I_alpha}
    args: dict[str, Any] = {} if preset is None else {"preset": preset}
    args.update({k: float(v) for k, v in props.items() if v is not None})
    if preset is None:
        missing = [k for k in _WING_PROPERTIES if props[k] is None]
        if missing:
            raise ConfigError(f"a uniform wing needs {', '.join(missing)} (or preset='goland')",
                              key="model.parameters.wing")
    from .sources import build_wing
    build_wing(dict(args))                       # checks the properties now
    params: dict[str, Any] = {"wing": args}
    params.update({k: v for k, v in (("speed", speed), ("density", density), ("mach", mach),
                                     ("n_modes", n_modes)) if v is not None})
    return BuiltinModel("wing", params)


def gtm_like(*, mach: Optional[float] = None, altitude_ft: Optional[float] = None,
             fuel_fraction: Optional[float] = None,
             n_modes: Optional[int] = None) -> BuiltinModel:
    """The GTM-like transport with an elastic wing (``builtin: gtm_like``, Section IV).

    Parameters
    ----------
    mach : float, optional
        Trim Mach number.
    altitude_ft : float, optional
        Trim pressure altitude [ft].
    fuel_fraction : float, optional
        Fuel fraction (0 empty, 1 full).
    n_modes : int, optional
        Elastic modes kept.

    Returns
    -------
    BuiltinModel
        Unset parameters take the generator's defaults.

    Examples
    --------
    >>> from ocmsweep import models
    >>> models.gtm_like(mach=0.8, altitude_ft=20000).parameters
    {'mach': 0.8, 'altitude_ft': 20000}
    """
    params = {k: v for k, v in (("mach", mach), ("altitude_ft", altitude_ft),
                                ("fuel_fraction", fuel_fraction), ("n_modes", n_modes))
              if v is not None}
    return BuiltinModel("gtm_like", params)


def _plain(value):
    """Nested mappings/sequences with numpy scalars turned into plain Python numbers."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        return value.item()
    return value
