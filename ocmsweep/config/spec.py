"""Scenario configuration: pydantic v2 schema, YAML loading and matrix shorthands.

A config names the controller's model, the true plant, the design weights and the sweep
axes.  Every model forbids unknown keys; every error is reported as one line
``key.path: message`` (:class:`ocmsweep.errors.ConfigError`).

Matrix shorthands (wherever a matrix is expected): a nested list, ``identity``, a scalar
(that many times the identity), or ``{diag: [..]}``.  Axis shorthands: a list of values,
``{log: [lo, hi], num: N}`` or ``{linear: [lo, hi], num: N}``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, Optional, Union

import numpy as np
import yaml
from pydantic import (AfterValidator, Field, PrivateAttr, ValidationError, field_validator,
                      model_validator)

from ..defaults import NU_LOG, NU_NUM
from ..errors import ConfigError
from .base import BooleanInput, Perturbation, RangeAxis, Strict, did_you_mean, one_value_list
from ..models.linear_model import LinearModel
from ..models.reader import read_text
from .simulation import SimulationSpec, TransientSpec, VerifySpec
from .tune import DeltaBoundarySpec, TuneSpec
from .limits import MAX_CONFIG_BYTES, MAX_CONFIG_NODES, Resources

__all__ = [
    "Config",
    "ResolvedAxis",
    "PERTURBATION_AXES",
    "EXTRA_AXES",
    "load_config",
    "parse_config",
    "resolve_matrix",
    "resolve_named_models",
    "resolve_axes",
    "config_to_yaml",
    "IDENTITY_WORDS",
    "matrix_word",
]

PERTURBATION_AXES = ("delta_A", "delta_B", "delta_C", "delta_D")
EXTRA_AXES = PERTURBATION_AXES + ("rho",)

_AXIS_META = {
    "nu_x": ("1", "OCM modification parameter nu_x"),
    "nu_y": ("1", "OCM modification parameter nu_y"),
    "delta_A": ("1", "relative perturbation of A (A_p = (1 + delta_A) A_c)"),
    "delta_B": ("1", "relative perturbation of B (B_p = (1 + delta_B) B_c)"),
    "delta_C": ("1", "relative perturbation of C (C_p = (1 + delta_C) C_c)"),
    "delta_D": ("1", "relative perturbation of D (D_p = (1 + delta_D) D_c)"),
    "rho": ("1", "LTR parameter rho of Eq. (31) (inf: no LTR)"),
}

NAME_MAX = 100                     # longest name / case name [characters]; file names stay < 255
_STEM = re.compile(rf"[A-Za-z0-9_][A-Za-z0-9_.-]{{0,{NAME_MAX - 1}}}")
# libyaml's emitter when PyYAML was built with it (same text as yaml.SafeDumper, faster)
_SAFE_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)

Number = Union[float, int]

#: The word shorthands of a matrix (any case): all mean the identity.
IDENTITY_WORDS = ("identity", "eye", "i")


def matrix_word(word: str) -> str:
    """Check a matrix given as a word: ``identity`` (also ``eye`` or ``I``, any case).

    Parameters
    ----------
    word : str
        The word as written in the config.

    Returns
    -------
    str
        ``word`` unchanged.

    Raises
    ------
    ValueError
        For any other word, with the closest shorthand when one is close.

    Examples
    --------
    >>> matrix_word("Eye")
    'Eye'
    >>> matrix_word("idenity")
    Traceback (most recent call last):
    ...
    ValueError: unknown matrix shorthand 'idenity' (did you mean 'identity'?); use 'identity', a number, {diag: [...]} or a nested list
    """
    if word.strip().lower() not in IDENTITY_WORDS:
        raise ValueError(f"unknown matrix shorthand {word!r}{did_you_mean(word, ['identity'])}; "
                         "use 'identity', a number, {diag: [...]} or a nested list")
    return word


MatrixSpec = Union[Annotated[str, AfterValidator(matrix_word)], Number, list[list[Number]],
                   list[Number], dict[str, Any]]


_Strict = Strict


AxisSpec = Annotated[Union[RangeAxis, list[Optional[float]]], one_value_list]


class FamilyMember(_Strict):
    """One file of a family given as a list: the file and its trim point."""

    file: str
    trim: dict[str, float]


class ModelSpec(_Strict):
    """A state-space model: inline matrices, a file, or a built-in generator.

    Inline: ``A``, ``B``, ``C`` (``D`` defaults to zeros) and optional channel names.
    File: ``file`` (``.mat`` v5/v7.3, ``.npz``, ``.h5``; relative to the config), ``variables``
    (names of A/B/C/D in the file), ``names`` (variables holding ``state_names``,
    ``input_names``, ``output_names``), ``trim_variables`` and ``trim`` to pick a member of a
    family, ``interpolate`` (only with ``consistent_basis: true``).  A family can also be a list
    of files: ``family: [{file: m078.mat, trim: {mach: 0.78}}, ...]`` with ``trim`` choosing one.
    Built-in: ``builtin: gtm_like`` (parameters ``mach``, ``altitude_ft``, ``fuel_fraction``,
    ``n_modes``) or ``builtin: wing`` (``wing: {preset: goland}`` or uniform properties,
    ``speed``, ``density``, ``mach``, ``n_modes``).
    ``groups``: named partitions ``{states|inputs|outputs: {group: [names or indices]}}``.
    """

    A: Optional[MatrixSpec] = None
    B: Optional[MatrixSpec] = None
    C: Optional[MatrixSpec] = None
    D: Optional[MatrixSpec] = None
    state_names: Optional[list[str]] = None
    input_names: Optional[list[str]] = None
    output_names: Optional[list[str]] = None
    file: Optional[str] = None
    family: Optional[list[FamilyMember]] = None
    variables: Optional[dict[str, str]] = None
    names: Optional[dict[Literal["state_names", "input_names", "output_names"], str]] = None
    trim_variables: list[str] = Field(default_factory=list)
    trim: dict[str, float] = Field(default_factory=dict)
    interpolate: bool = False
    consistent_basis: bool = False
    builtin: Optional[Literal["gtm_like", "wing"]] = None
    parameters: dict[str, Any] = Field(default_factory=dict)
    groups: dict[str, dict[str, list[Union[int, str]]]] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _one_source(self):
        inline = any(getattr(self, k) is not None for k in ("A", "B", "C", "D"))
        sources = [inline, self.file is not None, self.builtin is not None, self.family is not None]
        if sum(sources) > 1:
            raise ValueError("give the model inline (A, B, C, D), as a file, or as a builtin, "
                             "not several")
        if sum(sources) == 0 and not self._plant:
            raise ValueError("give the model inline (A, B, C), as file: or as builtin:")
        if inline and not self._plant and (self.A is None or self.B is None or self.C is None):
            missing = [k for k in "ABC" if getattr(self, k) is None]
            raise ValueError(f"missing matrix {', '.join(missing)}")
        return self

    _plant = False


class PlantSpec(ModelSpec):
    """True plant: a model like ``model`` (missing inline matrices taken from the model; no
    source at all means the model itself) and/or a multiplicative perturbation.

    The perturbation (and any ``sweep.delta_*`` axis) multiplies the plant's matrices.
    """

    perturbation: Perturbation = Field(default_factory=Perturbation)
    _plant = True


class WeightPair(_Strict):
    Q: MatrixSpec = "identity"
    R: MatrixSpec = "identity"


class KalmanSpec(WeightPair):
    rho: Optional[float] = None

    @field_validator("rho")
    @classmethod
    def _rho_positive(cls, v):
        if v is not None and not (v > 0):
            raise ValueError(f"must be > 0 (or null for no LTR), got {v}")
        return v


class DesignSpec(_Strict):
    """Design weights: LQR ``(A_c, B_c) ⇒ K_lqr``, Kalman ``(A_c, C_c) ⇒ L``, Lyapunov Q.

    ``reference_A`` replaces the default reference model ``A_c + B_c K_lqr`` (Eq. 4) by an
    explicit Hurwitz matrix (as Section V.B does with a model at another trim point);
    ``adapt_y: false`` drops the ``K_y`` term (``s = 1/nu_x``, Eq. 50); ``adapt_mask`` is the
    diagonal of ``G_x`` (Eq. 50).
    """

    lqr: WeightPair = Field(default_factory=WeightPair)
    kalman: KalmanSpec = Field(default_factory=KalmanSpec)
    lyapunov_Q: MatrixSpec = "identity"
    reference_A: Optional[list[list[float]]] = None
    adapt_y: bool = True
    adapt_mask: Optional[list[Union[float, str]]] = None

    @field_validator("adapt_mask")
    @classmethod
    def _mask01(cls, v):
        if v is not None and all(not isinstance(x, str) for x in v) and any(x not in (0, 1) for x in v):
            raise ValueError("entries must be 0 or 1 (Eq. 50), or state/group names")
        return v


def _default_nu():
    return RangeAxis(log=NU_LOG, num=NU_NUM)


class SweepSpec(_Strict):
    """Sweep axes: ``nu_x``, ``nu_y`` and optional ``delta_*`` and ``rho`` axes.

    ``diagonal: true`` evaluates only ``nu_x = nu_y = nu`` (the ``nu_x`` axis), which keeps
    large models cheap; ``nu_y`` must then be omitted.
    """

    diagonal: bool = False
    nu_x: AxisSpec = Field(default_factory=_default_nu)
    nu_y: Optional[AxisSpec] = None
    delta_A: Optional[AxisSpec] = None
    delta_B: Optional[AxisSpec] = None
    delta_C: Optional[AxisSpec] = None
    delta_D: Optional[AxisSpec] = None
    rho: Optional[AxisSpec] = None


class NormSpec(_Strict):
    """H_σ-2 model-difference norm (Eq. 30): ``sigma`` by hand, or ``max(0, α) + margin``."""

    sigma: Optional[float] = None
    margin: float = Field(default=1.0, gt=0)


class LyapunovSpec(_Strict):
    """Lyapunov bounds (Eqs. 8-14): ``R`` of the observer Lyapunov equation, ideal gains."""

    R: MatrixSpec = "identity"
    ideal: Literal["observer", "plant"] = "observer"


class DelaySpec(_Strict):
    """Delay margins (Section III.A.1): where the delay acts and how margins are computed.

    ``at``: ``both`` (plant and observer inputs, Eq. 22) or ``plant`` only; ``method``:
    ``auto`` (pencil up to ``max_pencil_states``, frequency method above), ``pencil``
    (Chen–Gu–Nett) or ``frequency`` (broken loop); ``grid``: ``diagonal`` (nu_x = nu_y, Fig. 1)
    or ``full`` (the whole (nu_x, nu_y) grid); ``tau_bounds``: y-range [s] of the plot.
    """

    at: Literal["both", "plant"] = "both"
    method: Literal["auto", "pencil", "frequency"] = "auto"
    max_pencil_states: int = Field(default=20, ge=1)
    grid: Literal["diagonal", "full"] = "diagonal"
    tau_bounds: Optional[tuple[float, float]] = None

    @field_validator("tau_bounds")
    @classmethod
    def _bounds(cls, v):
        if v is not None:
            lo, hi = v
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0 or hi <= lo:
                raise ValueError(f"must be finite with 0 <= lo < hi [s], got {list(v)}")
        return v


class PlotSpec(_Strict):
    """Extra figures; ``null`` draws them when the sweep has the axis they need."""

    max_nu_vs_norm: Optional[bool] = None
    ltr_trend: Optional[bool] = None


class FlutterSpec(_Strict):
    """``ocmsweep flutter``: aircraft map axes (``altitude_ft`` [ft], ``mach``, ``n_modes``
    list) or, for a wing, ``density`` [kg/m^3] and a ``speed`` axis [m/s]."""

    altitude_ft: Optional[AxisSpec] = None
    mach: Optional[AxisSpec] = None
    n_modes: Annotated[list[int], one_value_list] = Field(default_factory=list)
    density: Optional[float] = None
    speed: Optional[RangeAxis] = None


class SuppressionSpec(_Strict):
    """``ocmsweep flutter-suppression`` (Sections IV.B-V on ``gtm_like``): reference trim Mach
    (Section V.B: 0.70), design weights (fields of :class:`ocmsweep.suppression.servo.FlutterWeights`) and a
    ``nu_x`` axis on which the closed loop is also evaluated point by point."""

    reference_mach: float = Field(default=0.70, gt=0, lt=1)
    weights: dict[str, Optional[float]] = Field(default_factory=dict)
    nu_x: AxisSpec = Field(default_factory=lambda: RangeAxis(log=(0.1, 1e3), num=41))
    runs: "SuppressionRunsSpec" = Field(default_factory=lambda: SuppressionRunsSpec())

    @field_validator("nu_x")
    @classmethod
    def _nu_positive(cls, v):
        if isinstance(v, RangeAxis):
            lo, hi = v.log if v.log is not None else v.linear
            bad = [b for b in (lo, hi) if not b > 0]
        else:
            if len(v) == 0:
                raise ValueError("must list at least one value")
            bad = [b for b in v if b is None or not (math.isfinite(b) and b > 0)]
        if bad:
            raise ValueError(f"nu_x values must be finite numbers > 0, got {bad[0]}")
        return v


class SuppressionMapSpec(_Strict):
    """Transient map of run (c) over ``Γ_x`` scale × ``nu_x`` (``--simulate``, Eq. 33 limits)."""

    gamma_scale: list[float] = Field(min_length=1, max_length=10)
    nu_x: list[float] = Field(min_length=1, max_length=10)

    @field_validator("gamma_scale", "nu_x")
    @classmethod
    def _positive(cls, v):
        if any(not (math.isfinite(b) and b > 0) for b in v):
            raise ValueError("values must be finite numbers > 0")
        return v


class SuppressionRunsSpec(_Strict):
    """The three runs of Figs. 12-14 (``flutter-suppression --simulate``); fields of
    :class:`ocmsweep.suppression.runs.RunSettings` (defaults: ±2° doublet, 30 s, the paper's
    ``Γ_x`` mapped to physical deflection, ``nu_x`` = 35, Eq. 33 limits on, the step chosen
    from the loop's fastest rate (``dt: null``), each run checked at half its step).
    ``readings``: also run (c) under these readings of the paper's ``Γ_x`` units
    (:data:`ocmsweep.suppression.runs.GAMMA_READINGS`)."""

    t_final: float = Field(default=30.0, gt=0, le=600)
    dt: Optional[float] = Field(default=None, gt=0, le=0.01)
    amplitude_deg: float = Field(default=2.0, ge=0, le=20)
    width: float = Field(default=3.0, gt=0)
    t_start: float = Field(default=2.0, ge=0)
    nu_x: float = Field(default=35.0, gt=0)
    gamma_x_int: float = Field(default=0.00035, ge=0)
    gamma_x_elastic: float = Field(default=0.0021, ge=0)
    gamma_scale: float = Field(default=1.0, ge=0)
    normalise: bool = True
    limits: bool = True
    window: float = Field(default=15.0, gt=0)
    observer_input: Literal["commanded", "applied"] = "commanded"
    readings: list[Literal["deflection_ft", "modal_si", "modal_slug_ft", "gamma_deg"]] = Field(
        default_factory=list, max_length=4)
    map: Optional[SuppressionMapSpec] = None


class ChannelSpec(_Strict):
    """Keep only these inputs/outputs (names, group names or indices) of model and plant."""

    inputs: Optional[list[Union[int, str]]] = None
    outputs: Optional[list[Union[int, str]]] = None


class Config(_Strict):
    """A complete ocmsweep scenario file (see ``docs/`` and ``ocmsweep schema``).

    Examples
    --------
    >>> cfg = parse_config({"name": "toy", "model": {"A": [[-1]], "B": [[1]], "C": [[1]]}})
    >>> cfg.sweep.nu_x.num
    201
    """

    name: str
    description: str = ""
    model: ModelSpec
    _base_dir: Path = PrivateAttr(default_factory=Path.cwd)
    plant: PlantSpec = Field(default_factory=PlantSpec)
    channels: ChannelSpec = Field(default_factory=ChannelSpec)
    design: DesignSpec = Field(default_factory=DesignSpec)
    sweep: SweepSpec = Field(default_factory=SweepSpec)
    norm: NormSpec = Field(default_factory=NormSpec)
    lyapunov: LyapunovSpec = Field(default_factory=LyapunovSpec)
    delay: DelaySpec = Field(default_factory=DelaySpec)
    flutter: Optional[FlutterSpec] = None
    suppression: Optional[SuppressionSpec] = None
    plot: PlotSpec = Field(default_factory=PlotSpec)
    simulation: Optional[SimulationSpec] = None
    verify: Optional[VerifySpec] = None
    transient: Optional[TransientSpec] = None
    tune: Optional[TuneSpec] = None
    delta_boundary: Optional[DeltaBoundarySpec] = None
    resources: Resources = Field(default_factory=Resources, exclude=True)  # not in the results

    renamed_keys: ClassVar[dict[str, str]] = {
        "limits": "renamed to 'resources' (the resource limits: max_memory_bytes, "
                  "max_simulation_steps, ...); 'limits' is only a simulation run's input "
                  "limits"}

    @field_validator("name")
    @classmethod
    def _safe_stem(cls, v):
        return _check_stem(v, "name")

    @model_validator(mode="after")
    def _case_names(self):
        for i, case in enumerate(self.simulation.cases if self.simulation is not None else []):
            try:
                _check_stem(case.name, "case name")
            except ValueError as exc:
                raise ConfigError(str(exc), key=f"simulation.cases.{i}.name") from None
        return self

    @model_validator(mode="after")
    def _flutter_axes_fit_the_model(self):
        fl, kind = self.flutter, self.model.builtin
        if fl is None or kind not in ("wing", "gtm_like"):
            return self
        given = fl.model_fields_set
        wrong = (("altitude_ft", "mach", "n_modes") if kind == "wing"
                 else ("density", "speed"))
        for name in wrong:
            if name in given and getattr(fl, name) not in (None, []):
                what = ("an aircraft map axis (model.builtin: gtm_like); a wing's flutter "
                        "search runs over flutter.speed at flutter.density" if kind == "wing"
                        else "a wing search setting (model.builtin: wing); an aircraft's map "
                        "runs over flutter.altitude_ft x flutter.mach")
                raise ConfigError(f"is {what}", key=f"flutter.{name}")
        return self


@dataclass(frozen=True)
class ResolvedAxis:
    """One sweep axis with its values and metadata for HDF5 dimension scales."""

    name: str
    values: np.ndarray
    units: str
    long_name: str


def load_config(path, *, max_nodes: int = MAX_CONFIG_NODES) -> Config:
    """Read and validate a YAML config file.

    The file must be UTF-8 text of at most :data:`~ocmsweep.config.limits.MAX_CONFIG_BYTES`;
    its YAML node graph is counted with every alias expanded (without expanding anything)
    and refused above ``max_nodes`` nodes, before anything is constructed, validated or
    serialised (a "billion laughs" alias bomb stops here).

    Parameters
    ----------
    path : str or Path
        The YAML file; relative model/command files in it resolve against its folder.
    max_nodes : int
        Largest accepted number of YAML nodes with aliases expanded.

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        For a missing, binary or oversized file, malformed YAML, too many expanded nodes
        or any schema violation (one line, key path).

    Examples
    --------
    >>> cfg = load_config("configs/two_state.yaml")      # doctest: +SKIP
    """
    path = Path(path)
    key = str(path)
    text = read_text(path, key=key, max_bytes=MAX_CONFIG_BYTES, what="config file")
    try:
        data = _safe_load_bounded(text, max_nodes, key)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise ConfigError(f"malformed YAML{where}: {problem}", key=key) from None
    if not isinstance(data, dict):
        raise ConfigError("the config must be a YAML mapping (key: value pairs)", key=key)
    return parse_config(data, base_dir=path.resolve().parent)


class ConfigLoader(yaml.SafeLoader):
    """PyYAML's safe loader with two YAML 1.1 traps closed.

    * A mapping with the same key twice is an error (PyYAML keeps the last one silently):
      ``duplicate key 'name' (line 1 and line 2)``.
    * Only ``true``/``false`` (any case) are booleans, as in YAML 1.2; YAML 1.1's ``yes``,
      ``no``, ``on``, ``off``, ``y``, ``n`` stay strings, so ``nu_x: [yes, 2.0]`` is refused
      as not a number instead of read as 1 (``adapt_y: yes`` still works: the schema reads
      the string as a boolean where it expects one).

    Examples
    --------
    >>> yaml.load("a: [yes, on, true]", Loader=ConfigLoader)
    {'a': ['yes', 'on', True]}
    >>> yaml.load("name: t\\nname: u", Loader=ConfigLoader)   # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    yaml.constructor.ConstructorError: while constructing a mapping...found duplicate key 'name' (first at line 1)...
    """

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            self.flatten_mapping(node)
            seen = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=deep)
                try:
                    first = seen.get(key)
                except TypeError:            # an unhashable key: the base class reports it
                    continue
                if first is not None:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping", node.start_mark,
                        f"found duplicate key {key!r} (first at line {first.line + 1})",
                        key_node.start_mark)
                seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)


ConfigLoader.yaml_implicit_resolvers = {
    ch: [(tag, rx) for tag, rx in rs if tag != "tag:yaml.org,2002:bool"]
    for ch, rs in yaml.SafeLoader.yaml_implicit_resolvers.items()}
ConfigLoader.add_implicit_resolver("tag:yaml.org,2002:bool",
                                   re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                                   list("tTfF"))


def _safe_load_bounded(text: str, max_nodes: int, key: str):
    """``yaml.safe_load`` (:class:`ConfigLoader`) that first counts the composed graph's
    nodes, aliases expanded."""
    loader = ConfigLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        n = _expanded_nodes(node, max_nodes)
        if n < 0:
            raise ConfigError("the YAML has a recursive alias (a node that contains itself)",
                              key=key)
        if n > max_nodes:
            raise ConfigError(f"the YAML expands to more than {max_nodes} nodes (aliases "
                              "counted each time they are used); refusing to load it", key=key)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def _expanded_nodes(root, cap: int) -> int:
    """Nodes of the tree a YAML node graph stands for (shared nodes counted per use).

    Memoised per node, so an alias bomb is counted in time linear in the file; stops
    counting once past ``cap``.  A recursive alias has no finite expansion (-1).
    """
    size: dict = {}
    active: set = set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        nid = id(node)
        if done:
            active.discard(nid)
            kids = (node.value if isinstance(node, yaml.SequenceNode) else
                    [x for kv in node.value for x in kv])
            size[nid] = min(cap + 1, 1 + sum(size[id(k)] for k in kids))
            continue
        if nid in size:
            continue
        if isinstance(node, yaml.ScalarNode):
            size[nid] = 1
            continue
        if nid in active:
            return -1                             # recursive alias
        active.add(nid)
        stack.append((node, True))
        kids = (node.value if isinstance(node, yaml.SequenceNode) else
                [x for kv in node.value for x in kv])
        for k in kids:
            if id(k) in active:
                return -1
            if id(k) not in size:
                stack.append((k, False))
    return size[id(root)]


def parse_config(data: dict, *, base_dir=None) -> Config:
    """Validate a config given as a dict (as loaded from YAML).

    Parameters
    ----------
    data : dict
        The config as plain Python data (what ``yaml.safe_load`` returns).
    base_dir : str or Path, optional
        Where relative model file paths are looked up (the config's directory; default:
        the working directory).

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        For any schema violation, as ``key.path: message``.

    Examples
    --------
    >>> cfg = parse_config({"name": "toy", "model": {"A": [[-1]], "B": [[1]], "C": [[1]]}})
    >>> cfg.design.kalman.rho is None
    True
    """
    try:
        cfg = Config.model_validate(data)
        cfg._base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
        return cfg
    except ValidationError as exc:
        err = _main_error(exc.errors())
        parts = [str(p) for p in err["loc"] if not _is_union_tag(p)]
        if err["type"] in ("unknown_key", "renamed_key"):
            parts.append(str(err["ctx"]["key"]))
        loc = ".".join(parts) or "config"
        msg = err["msg"].replace("Value error, ", "")
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        elif isinstance(err.get("input"), BooleanInput):
            msg = (f"expected a number, got the boolean {str(err['input'].value).lower()}")
        elif (err["type"] in ("float_parsing", "int_parsing") and isinstance(err.get("input"), str)
              and err["input"].lower() in _YAML11_BOOLEANS):
            msg = f"expected a number, got {err['input']!r} (a YAML 1.1 boolean word)"
        raise ConfigError(msg.splitlines()[0], key=loc) from None


_YAML11_BOOLEANS = {"yes", "no", "on", "off", "y", "n"}


def _main_error(errors: list) -> dict:
    """The error to report: a boolean given for a number first; for a list given to a
    union of a model and a list, the list arm's (deeper) error rather than "not a dict"."""
    for e in errors:
        if isinstance(e.get("input"), BooleanInput):
            return e
    err = errors[0]
    if err["type"] in ("model_type", "dict_type", "model_attributes_type") \
            and isinstance(err.get("input"), list):
        deeper = [e for e in errors[1:] if len(e["loc"]) > len(err["loc"])
                  and e["loc"][:len(err["loc"]) - 1] == err["loc"][:-1]]
        if deeper:
            return deeper[0]
    return err


def config_to_yaml(cfg: Config) -> str:
    """The resolved config (defaults filled in) as a YAML string.

    Every field of the schema is written, defaults and ``null`` values included, in the
    schema's field order (not sorted), except in the run settings
    (:class:`~ocmsweep.config.simulation.RunSpec`: ``simulation.defaults`` and ``cases``,
    ``verify.run``, ``transient.run``), which list only the fields set (an explicit
    ``null`` included): an unset field falls back to ``defaults``, a ``null`` overrides it,
    so ``parse_config`` of the text gives back the same config and cases.  ``resources`` is
    left out (it is excluded from the dump: not part of the results).  This is the text
    stored in the HDF5 results.  Emitted with libyaml's ``CSafeDumper`` when PyYAML has it
    (the same text as ``yaml.safe_dump``, byte for byte, several times faster for a large
    inline model), otherwise with ``yaml.SafeDumper``.

    Parameters
    ----------
    cfg : Config
        A validated config (from :func:`load_config` or :func:`parse_config`).

    Returns
    -------
    str
        The YAML document (a mapping; matrices as nested lists).

    Examples
    --------
    >>> cfg = parse_config({"name": "toy", "model": {"A": [[-1]], "B": [[1]], "C": [[1]]}})
    >>> config_to_yaml(cfg).splitlines()[:3]
    ['name: toy', "description: ''", 'model:']
    >>> "sweep:" in config_to_yaml(cfg)          # defaults are filled in
    True
    """
    return yaml.dump(cfg.model_dump(mode="json", exclude_none=False), Dumper=_SAFE_DUMPER,
                     sort_keys=False)


def resolve_matrix(spec, shape: tuple[int, int], key: str) -> np.ndarray:
    """Expand a matrix shorthand to an array of ``shape``.

    Accepts ``identity`` (also ``eye`` or ``i``, any case), a finite scalar (that many times
    the identity), ``{diag: [..]}`` or a nested list.  The first three need a square
    ``shape``; a flat list is accepted for a row or column shape (``n == 1`` or ``m == 1``).

    Parameters
    ----------
    spec : str, int, float, dict or list
        The shorthand as it appears in the config (e.g. ``design.lqr.Q``).
    shape : tuple of int
        ``(n, m)``, the shape the matrix must have.
    key : str
        Config key path used in error messages (e.g. ``"design.lqr.Q"``).

    Returns
    -------
    numpy.ndarray
        A float array of shape ``shape``.

    Raises
    ------
    ConfigError
        With key ``key`` (or ``key.diag``): unknown string shorthand, a square-only shorthand
        for a non-square ``shape``, wrong number of ``diag`` entries, non-numeric or
        non-finite entries, or a list of the wrong shape.

    Examples
    --------
    >>> resolve_matrix("identity", (2, 2), "design.lqr.Q")
    array([[1., 0.],
           [0., 1.]])
    >>> resolve_matrix(3, (2, 2), "design.lqr.Q")
    array([[3., 0.],
           [0., 3.]])
    >>> resolve_matrix({"diag": [1, 2]}, (2, 2), "design.lqr.Q")
    array([[1., 0.],
           [0., 2.]])
    >>> resolve_matrix([1, 2], (2, 1), "command.B_ref")
    array([[1.],
           [2.]])
    >>> resolve_matrix([[1, 2]], (2, 2), "design.lqr.Q")
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: design.lqr.Q: must have shape (2, 2), got (1, 2)
    """
    return _representable(_resolve_matrix(spec, shape, key), key)


#: Magnitudes a design matrix entry may have (beyond them products and inverses of the
#: weights under- or overflow float64: an LQR ``R`` of 1e-320 has an infinite inverse).
MATRIX_MAGNITUDE = (1e-150, 1e150)


def _representable(arr: np.ndarray, key: str) -> np.ndarray:
    mag = np.abs(arr[arr != 0])
    lo, hi = MATRIX_MAGNITUDE
    if mag.size and (mag.min() < lo or mag.max() > hi):
        bad = mag.min() if mag.min() < lo else mag.max()
        raise ConfigError(f"entries must be 0 or between {lo:g} and {hi:g} in magnitude, got "
                          f"{bad:.3g} (its products and inverse would under- or overflow)",
                          key=key)
    return arr


def _resolve_matrix(spec, shape: tuple[int, int], key: str) -> np.ndarray:
    n, m = shape
    if isinstance(spec, str):
        try:
            matrix_word(spec)
        except ValueError as exc:
            raise ConfigError(str(exc), key=key) from None
        if n != m:
            raise ConfigError(f"'identity' needs a square matrix, here {n}x{m}", key=key)
        return np.eye(n)
    if isinstance(spec, dict):
        if set(spec) != {"diag"}:
            raise ConfigError("a matrix mapping must be {diag: [...]}", key=key)
        d = _finite_array(spec["diag"], f"{key}.diag").ravel()
        if n != m or d.size != n:
            raise ConfigError(f"diag needs {n} entries for a {n}x{m} matrix, got {d.size}", key=key)
        return np.diag(d)
    if isinstance(spec, (int, float)):
        if not math.isfinite(spec):
            raise ConfigError("must be a finite number", key=key)
        if n != m:
            raise ConfigError(f"a scalar means scalar*identity, needs a square matrix, here {n}x{m}",
                              key=key)
        return float(spec) * np.eye(n)
    arr = _finite_array(spec, key)
    if arr.ndim == 1 and (n == 1 or m == 1):
        arr = arr.reshape(n, m) if arr.size == n * m else arr
    if arr.shape != (n, m):
        raise ConfigError(f"must have shape ({n}, {m}), got {arr.shape}", key=key)
    return arr


def resolve_named_models(cfg: Config):
    """Model and plant base as :class:`~ocmsweep.models.files.NamedModel` (names, groups).

    The model comes from ``model`` (inline matrices, file, family or builtin).  The plant
    base is ``plant`` when it names its own source; inline ``plant`` matrices replace the
    model's matrices one by one (missing ones are the model's); with no plant source at all
    the plant base is the model itself.  The multiplicative ``plant.perturbation`` and the
    ``sweep.delta_*`` axes are *not* applied here.  ``channels`` selects inputs/outputs of
    both.  Checks that they match (same inputs and outputs, n_c ≤ n_p).

    Parameters
    ----------
    cfg : Config
        A validated config; relative model files resolve against its base directory.

    Returns
    -------
    named_model : NamedModel
        The controller's model ``(A_c, B_c, C_c, D_c)`` with channel names and groups.
    named_plant : NamedModel
        The unperturbed plant ``(A_p, B_p, C_p, D_p)``.

    Raises
    ------
    ConfigError
        ``model.*``/``plant.*``/``channels`` for a bad matrix, file or channel selection;
        ``plant.B``/``plant.C`` when the numbers of inputs/outputs differ; ``plant.A`` when
        the plant has fewer states than the model.

    Examples
    --------
    >>> cfg = parse_config({"name": "toy",
    ...                     "model": {"A": [[-1, 0], [0, -2]], "B": [[1], [1]], "C": [[1, 0]]},
    ...                     "plant": {"A": [[-1, 0.1], [0, -2]]}})
    >>> model, plant = resolve_named_models(cfg)
    >>> plant.model.A
    array([[-1. ,  0.1],
           [ 0. , -2. ]])
    >>> plant.model.B                           # taken from the model
    array([[1.],
           [1.]])
    """
    from ..models.files import NamedModel
    from ..models.sources import build_named_model, select_channels

    base = cfg._base_dir
    m = cfg.model
    if m.file is None and m.builtin is None and m.family is None:
        m = m.model_copy(update={k: _raw(getattr(m, k), None, f"model.{k}") for k in "ABCD"
                                 if getattr(m, k) is not None})
    named_model = build_named_model(m, base_dir=base, key="model")
    p = cfg.plant
    if p.file is not None or p.builtin is not None or p.family is not None:
        named_plant = build_named_model(p, base_dir=base, key="plant")
    elif any(getattr(p, k) is not None for k in "ABCD"):
        mdl = named_model.model
        A = _raw(p.A, mdl.A, "plant.A")
        B = _raw(p.B, mdl.B, "plant.B")
        C = _raw(p.C, mdl.C, "plant.C")
        D = _raw(p.D, mdl.D, "plant.D") if p.D is not None else None
        plant = LinearModel.from_matrices(A, B, C, D, key="plant")
        if p.D is None and plant.D.shape == mdl.D.shape:
            plant = LinearModel(plant.A, plant.B, plant.C, mdl.D.copy())
        named_plant = NamedModel(model=plant, input_names=named_model.input_names,
                                 output_names=named_model.output_names, groups=named_model.groups)
    else:
        named_plant = named_model
    ch = cfg.channels.model_dump()
    if ch["inputs"] is not None or ch["outputs"] is not None:
        named_model = select_channels(named_model, ch, key="channels")
        named_plant = select_channels(named_plant, ch, key="channels")
    model, plant = named_model.model, named_plant.model
    if plant.n_inputs != model.n_inputs:
        raise ConfigError(f"plant has {plant.n_inputs} inputs, the model {model.n_inputs}", key="plant.B")
    if plant.n_outputs != model.n_outputs:
        raise ConfigError(f"plant has {plant.n_outputs} outputs, the model {model.n_outputs}",
                          key="plant.C")
    if plant.n_states < model.n_states:
        raise ConfigError(f"plant has {plant.n_states} states, fewer than the model's "
                          f"{model.n_states} (n_c <= n_p is required)", key="plant.A")
    return named_model, named_plant


def resolve_axes(cfg: Config) -> tuple[list[ResolvedAxis], ResolvedAxis, Optional[ResolvedAxis]]:
    """Extra (scenario) axes in canonical order, and the ``nu_x``/``nu_y`` axes.

    ``nu_y`` is ``None`` when ``design.adapt_y`` is false (then ``s = 1/nu_x``) or with
    ``sweep.diagonal`` (then ``s = 2/nu``); otherwise it defaults to the ``nu_x`` axis.
    ``rho`` values of ``null`` (no LTR) are represented as ``inf``.  The canonical order of
    the extra axes is :data:`EXTRA_AXES` (``delta_A``, ``delta_B``, ``delta_C``,
    ``delta_D``, ``rho``), of which only those present in ``sweep`` are returned.

    Parameters
    ----------
    cfg : Config
        A validated config; its ``sweep`` and ``design.adapt_y`` are read.

    Returns
    -------
    extra : list of ResolvedAxis
        The scenario axes present, in canonical order (possibly empty).
    nu_x : ResolvedAxis
        The ``nu_x`` axis (all values > 0).
    nu_y : ResolvedAxis or None
        The ``nu_y`` axis, or ``None`` as described above.

    Raises
    ------
    ConfigError
        ``sweep.<axis>`` for an empty list, ``null`` outside the ``rho`` axis, non-finite
        values, ``nu`` values ≤ 0, ``rho`` ≤ 0, or a ``nu_y`` axis given when it is not used.

    Examples
    --------
    >>> cfg = parse_config({"name": "toy", "model": {"A": [[-1]], "B": [[1]], "C": [[1]]},
    ...                     "sweep": {"nu_x": [0.1, 1, 10], "rho": [None, 1.0]}})
    >>> extra, nu_x, nu_y = resolve_axes(cfg)
    >>> [(a.name, a.values.tolist()) for a in extra]
    [('rho', [inf, 1.0])]
    >>> nu_y.values                             # defaults to the nu_x axis
    array([ 0.1,  1. , 10. ])
    """
    sw = cfg.sweep
    nu_x = _axis("nu_x", sw.nu_x, positive=True)
    if cfg.design.adapt_y and not sw.diagonal:
        nu_y = _axis("nu_y", sw.nu_y if sw.nu_y is not None else sw.nu_x, positive=True)
    else:
        if sw.nu_y is not None:
            why = ("K_y is not adapted (design.adapt_y: false)" if not cfg.design.adapt_y
                   else "sweep.diagonal is true (nu_y = nu_x)")
            raise ConfigError(f"{why}; remove this axis", key="sweep.nu_y")
        nu_y = None
    extra = []
    for name in EXTRA_AXES:
        spec = getattr(sw, name)
        if spec is not None:
            extra.append(_axis(name, spec, positive=(name == "rho")))
    return extra, nu_x, nu_y


def _axis(name, spec, positive) -> ResolvedAxis:
    key = f"sweep.{name}"
    if isinstance(spec, RangeAxis):
        vals = spec.values()
    else:
        if len(spec) == 0:
            raise ConfigError("must list at least one value", key=key)
        if name == "rho":
            vals = np.array([np.inf if v is None else v for v in spec], dtype=float)
        else:
            if any(v is None for v in spec):
                raise ConfigError("null is only allowed on the rho axis", key=key)
            vals = np.array(spec, dtype=float)
    if name == "rho":
        bad = ~(vals > 0) | np.isnan(vals)
        if np.any(bad):
            raise ConfigError(f"rho must be > 0 (or null for no LTR), got {vals[bad][0]}", key=key)
    elif not np.all(np.isfinite(vals)):
        raise ConfigError("values must be finite numbers", key=key)
    if positive and name != "rho" and np.any(vals <= 0):
        raise ConfigError(f"nu must be > 0, got {vals[vals <= 0][0]}", key=key)
    units, long_name = _AXIS_META[name]
    return ResolvedAxis(name=name, values=vals, units=units, long_name=long_name)


def _check_stem(v: str, what: str) -> str:
    """A name that becomes part of output file names: a safe, bounded file stem."""
    if not _STEM.fullmatch(v):
        shown = v if len(v) <= 40 else f"{v[:40]}... ({len(v)} characters)"
        raise ValueError(f"must be 1-{NAME_MAX} characters from A-Z a-z 0-9 _ . - starting "
                         f"with a letter, digit or _ (the {what} names output files), "
                         f"got {shown!r}")
    return v


def _raw(spec, default, key):
    if spec is None:
        return default
    if isinstance(spec, (str, dict)) or isinstance(spec, (int, float)) and not isinstance(spec, bool):
        if isinstance(spec, (int, float)):
            return _finite_array(spec, key)
        raise ConfigError("model matrices must be given as numbers or nested lists", key=key)
    return _finite_array(spec, key)


def _finite_array(value, key) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError("must be a matrix of numbers (a list of equal-length rows)", key=key) from None
    if not np.all(np.isfinite(arr)):
        raise ConfigError("contains non-finite numbers (nan or inf)", key=key)
    return arr


def _is_union_tag(p) -> bool:
    s = str(p)
    return s.startswith(("list[", "dict[", "tuple[", "RangeAxis", "str", "float", "int",
                         "function-", "union["))
