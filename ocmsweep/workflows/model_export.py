"""``ocmsweep model export`` / ``ocmsweep export``: models, designs and results for MATLAB."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

from ..defaults import OUT_DIR
from ..config.spec import Config, load_config, resolve_named_models
from ..errors import ConfigError
from ..io.hdf5 import atomic_path, check_targets, ensure_out_dir
from ..models.linear_model import perturb
from ..models.files import NamedModel, variable_names, write_model
from ..sweeps.lock import result_lock

__all__ = ["model_export", "config_design", "export_mat", "ModelExport"]

_SUFFIX = {"mat": ".mat", "npz": ".npz", "h5": ".h5"}


@dataclass(frozen=True, repr=False)
class ModelExport:
    """The file ``model export`` wrote and what it holds.

    Usable as a path (``os.PathLike``: ``np.load(export)``, ``scipy.io.loadmat(export)``).

    Attributes
    ----------
    path : Path
        The file written (``<out_dir>/<name>_models.<format>``).
    format : str
        ``mat`` (MATLAB v5), ``npz`` or ``h5``.
    name : str
        The config's name.
    model : NamedModel
        The controller's model (``model_A`` …; its ``model.model`` is a
        :class:`~ocmsweep.models.linear_model.LinearModel`).
    plant : NamedModel
        The plant with ``plant.perturbation`` applied (``plant_A`` …).
    design : dict
        The ``design_*`` arrays written (empty when the design was left out).
    variables : tuple of str
        The variables in the file, as its index lists them (sorted).
    note : str or None
        Why the design was left out (``design=None`` and no design possible).

    Examples
    --------
    >>> import tempfile
    >>> e = model_export(config="configs/two_state.yaml", fmt="npz", out_dir=tempfile.mkdtemp())
    >>> print(repr(e).splitlines()[0])     # doctest: +ELLIPSIS
    ModelExport 'two_state': .../two_state_models.npz (npz), model 2 states, 1 input, 1 output; ...
    >>> e.summary()["plant"]["n_states"], "design_K_lqr" in e.variables
    (2, True)
    """

    path: Path
    format: str
    name: str
    model: NamedModel
    plant: NamedModel
    design: dict
    variables: tuple = ()
    note: Optional[str] = None

    def __fspath__(self) -> str:
        return str(self.path)

    def _models(self) -> dict:
        return {"model": self.model, "plant": self.plant}

    def summary(self) -> dict:
        """What was written (JSON-ready).

        Returns
        -------
        dict
            ``name``, ``path``, ``format``, ``variables``, ``design`` (bool), ``note`` and per
            ``model``/``plant``: ``n_states``, ``n_inputs``, ``n_outputs``, ``state_names``,
            ``input_names``, ``output_names`` (python-control's ``x[i]``, ``u[i]``, ``y[i]``
            where unnamed).

        Examples
        --------
        >>> import tempfile
        >>> e = model_export(config="configs/scalar.yaml", out_dir=tempfile.mkdtemp())
        >>> e.summary()["model"]["state_names"], e.summary()["design"]
        (['x[0]'], True)
        """
        def dims(nm):
            m = nm.model
            return {"n_states": m.n_states, "n_inputs": m.n_inputs, "n_outputs": m.n_outputs,
                    **{f"{k[:-1]}_names": list(m.signal_names(k))
                       for k in ("states", "inputs", "outputs")}}
        return {"name": self.name, "path": str(self.path), "format": self.format,
                "variables": list(self.variables), "design": bool(self.design), "note": self.note,
                "model": dims(self.model), "plant": dims(self.plant)}

    def save(self, path) -> Path:
        """Write the same variables to another file (atomically); its format from the
        suffix (``.mat``, ``.npz``, ``.h5``).

        Parameters
        ----------
        path : str or Path
            Target file (its folder must exist).

        Returns
        -------
        Path

        Raises
        ------
        ConfigError
            An unknown suffix (key ``path``) or a file that cannot be written.

        Examples
        --------
        >>> import tempfile, pathlib, numpy as np
        >>> out = pathlib.Path(tempfile.mkdtemp())
        >>> e = model_export(config="configs/scalar.yaml", out_dir=out)
        >>> sorted(np.load(e.save(out / "copy.npz")).files) == sorted(e.variables)
        True
        """
        path = Path(path)
        fmt = next((f for f, suf in _SUFFIX.items() if path.suffix.lower() == suf), None)
        if fmt is None:
            raise ConfigError(f"unknown suffix {path.suffix!r}; use .mat, .npz or .h5",
                              key="path")
        return _write_file(self._models(), self.design, path, fmt)

    def to_mat(self, path) -> Path:
        """Write the variables as MATLAB v5 ``.mat`` (:meth:`save` with a ``.mat`` path).

        Parameters
        ----------
        path : str or Path
            Target ``.mat`` file.

        Returns
        -------
        Path

        Raises
        ------
        ConfigError
            ``path`` does not end in ``.mat`` (key ``path``).

        Examples
        --------
        >>> import tempfile, pathlib, scipy.io
        >>> out = pathlib.Path(tempfile.mkdtemp())
        >>> e = model_export(config="configs/scalar.yaml", fmt="npz", out_dir=out)
        >>> scipy.io.loadmat(e.to_mat(out / "scalar.mat"))["plant_A"]
        array([[1.]])
        """
        path = Path(path)
        if path.suffix.lower() != ".mat":
            raise ConfigError("to_mat needs a .mat file name", key="path")
        return self.save(path)

    def _lines(self):
        def dims(nm):
            m = nm.model
            return (f"{m.n_states} state{'s' * (m.n_states != 1)}, {m.n_inputs} "
                    f"input{'s' * (m.n_inputs != 1)}, {m.n_outputs} "
                    f"output{'s' * (m.n_outputs != 1)}")
        head = (f"ModelExport {self.name!r}: {self.path} ({self.format}), model {dims(self.model)}; "
                f"plant {dims(self.plant)}")
        design = (f"design: {len(self.design)} variables ({', '.join(sorted(self.design)[:4])}"
                  f"{', …' if len(self.design) > 4 else ''})" if self.design
                  else f"design: not written{f' ({self.note})' if self.note else ''}")
        names = "  ".join(f"{k}: {', '.join(self.plant.model.signal_names(k)[:6])}"
                          + (" …" if len(self.plant.model.signal_names(k)) > 6 else "")
                          for k in ("states", "inputs", "outputs"))
        return [head, "  " + design, "  " + names]

    def __repr__(self) -> str:
        return "\n".join(self._lines())

    def _repr_html_(self) -> str:
        import html
        head, *rest = self._lines()
        return (f"<div><b>{html.escape(head)}</b><ul>"
                + "".join(f"<li>{html.escape(r.strip())}</li>" for r in rest) + "</ul></div>")


def model_export(*, config, fmt: str = "mat", out_dir=OUT_DIR, design: Optional[bool] = None,
                 note: Optional[Callable[[str], None]] = None) -> ModelExport:
    """Write ``<out_dir>/<name>_models.<fmt>`` with ``model_*``, ``plant_*`` and ``design_*``.

    The plant is the config's plant with its ``plant.perturbation`` applied (sweep axes are
    not applied).  ``mat`` is MATLAB v5 (``load`` reads it directly).  With ``design`` the OCM
    design of the config is included (``design_K_lqr``, ``design_L``, ``design_P``,
    ``design_A_ref``, ``design_K_ad_inf_unit``, ``design_G_x``, ``design_A_0``, ``design_A_1``,
    ``design_rho``; see :data:`ocmsweep.io.matlab.DESIGN_VARIABLES`); in ``h5`` they form the
    group ``design``.  ``design=None`` (default) includes it when the config has one (a model
    with inputs whose design succeeds) and otherwise calls ``note(reason)``; ``design=True``
    raises the design's error instead; ``False`` leaves it out.  The file is written
    atomically under the result lock.

    Parameters
    ----------
    config : str, Path or Config
        YAML path or a validated config.
    fmt : {"mat", "npz", "h5"}
        ``--format`` of the file.
    out_dir : str or Path
        Output directory (created if missing).
    design : bool or None
        Include the design variables: ``None`` when possible, ``True`` always (or raise),
        ``False`` never.
    note : callable, optional
        ``note(text)`` when ``design=None`` and the design is left out (why).

    Returns
    -------
    ModelExport
        The file ``<out_dir>/<name>_models.<fmt>`` (``.path``; the result is also a path
        itself) and what it holds.

    Raises
    ------
    ConfigError
        ``--format`` for an unknown format; any error resolving the models; a lock held by
        another run.
    OcmSweepError
        With ``design=True``, when the design fails.

    Examples
    --------
    >>> import tempfile, scipy.io
    >>> exported = model_export(config="configs/two_state.yaml", out_dir=tempfile.mkdtemp())
    >>> exported.path.name, exported.format
    ('two_state_models.mat', 'mat')
    >>> m = scipy.io.loadmat(exported)
    >>> m["plant_A"]                              # (1 + delta_A) A_c, delta_A = 0.05
    array([[1.05 , 2.1  ],
           [1.05 , 0.525]])
    >>> sorted(k for k in m if k.startswith("design_"))[:4]
    ['design_A_0', 'design_A_1', 'design_A_ref', 'design_G_x']
    """
    cfg = config if isinstance(config, Config) else load_config(config)
    if fmt not in _SUFFIX:
        raise ConfigError(f"unknown format {fmt!r}; use mat, npz or h5", key="--format")
    path = Path(out_dir) / f"{cfg.name}_models{_SUFFIX[fmt]}"
    return _write_models(cfg, path, fmt=fmt, design=design, note=note)


def _write_models(cfg, path: Path, *, fmt: str, design, note) -> ModelExport:
    """Write the models (and design) of ``cfg`` to exactly ``path``: checked before any work,
    written atomically under the result lock."""
    check_targets([path])                                      # before any work
    named_model, named_plant = resolve_named_models(cfg)
    plant = NamedModel(model=perturb(named_plant.model, **cfg.plant.perturbation.model_dump()),
                       state_names=named_plant.state_names, input_names=named_plant.input_names,
                       output_names=named_plant.output_names)
    extra, why = None, None
    if design or design is None:
        from ..errors import OcmSweepError
        from ..io.matlab import design_variables

        try:
            extra = design_variables(*config_design(cfg))
        except OcmSweepError as exc:
            if design:
                raise
            why = f"no design written ({exc})"
            if note is not None:
                note(why)
    ensure_out_dir(path.parent)
    models = {"model": named_model, "plant": plant}
    with result_lock(path):                                    # one writer per result
        _write_file(models, extra or {}, path, fmt)
    return ModelExport(path=path, format=fmt, name=cfg.name, model=named_model, plant=plant,
                       design=dict(extra or {}), variables=tuple(variable_names(path)),
                       note=why)


def _write_file(models: dict, extra: dict, path: Path, fmt: str) -> Path:
    """``write_model`` to a temporary file renamed onto ``path``."""
    with atomic_path(path) as tmp:
        tmp_fmt = tmp.with_suffix(_SUFFIX[fmt])
        try:
            write_model(models, tmp_fmt, fmt=fmt, extra=extra or None)
            tmp_fmt.replace(tmp)
        except OSError as exc:
            raise ConfigError(f"cannot write {str(path)!r}: {exc.strerror or exc}",
                              key="--out") from None
        finally:
            if tmp_fmt != tmp:
                tmp_fmt.unlink(missing_ok=True)
    return path


def config_design(config):
    """The OCM design of a config and its A_cl∞ at the config's plant.

    Returns ``(design, closed_loop)``: :class:`~ocmsweep.core.ocm.OcmDesign` (K_lqr, L, P,
    A_ref, K_ad∞ per unit s) and :class:`~ocmsweep.core.ocm.AsymptoticClosedLoop`
    (``A_cl∞ = A_0 + s A_1``, Eq. 18) with ``plant.perturbation`` applied (sweep axes are not).
    The design uses ``design.kalman.rho`` (Eq. 31).

    Parameters
    ----------
    config : str, Path or Config
        YAML path or a validated config.

    Returns
    -------
    design : OcmDesign
    closed_loop : AsymptoticClosedLoop

    Raises
    ------
    ConfigError
        For an invalid config.
    OcmSweepError
        When the design fails (e.g. :class:`~ocmsweep.errors.DesignError`).

    Examples
    --------
    >>> d, cl = config_design("configs/two_state.yaml")
    >>> cl.A_0.shape                          # n_p + 2 n_c = 6 for Eq. (29)
    (6, 6)
    >>> d.K_lqr
    array([[-4.6609583 , -5.70130784]])
    """
    from ..core.ocm import asymptotic_closed_loop, design_ocm
    from ..sweeps.region import build_region_task

    cfg = config if isinstance(config, Config) else load_config(config)
    task = build_region_task(cfg)[0]
    w = task.weights
    d = design_ocm(task.model, Q_lqr=w.Q_lqr, R_lqr=w.R_lqr, Q_est=w.Q_est, R_est=w.R_est,
                   Q_lyap=w.Q_lyap, rho=w.rho, G_x=w.G_x, A_ref=w.A_ref)
    return d, asymptotic_closed_loop(d, perturb(task.plant_base, **task.perturbation))


def export_mat(*, source, out: Optional[Path] = None, design: Optional[bool] = None,
               note: Optional[Callable[[str], None]] = None) -> Path:
    """Export a result file (``.h5``) or a config's models and design (``.yaml``) to ``.mat``.

    ``out``: a ``.mat`` file name, or a directory (default: the result file's directory, or
    ``results`` for a config); the file is then ``<stem>.mat`` (``<name>_models.mat`` for a
    config, the same file as ``model export --format mat``).

    Parameters
    ----------
    source : str or Path
        A result file (``.h5``, converted by :func:`ocmsweep.io.matlab.export_result_mat`)
        or a config (``.yaml``/``.yml``, exported by :func:`model_export`).
    out : Path, optional
        Target ``.mat`` file or directory (see above).
    design : bool or None
        For a config: as in :func:`model_export`; ignored for a result file.
    note : callable, optional
        For a config: as in :func:`model_export`.

    Returns
    -------
    Path
        The ``.mat`` file written.

    Raises
    ------
    ConfigError
        ``RESULT`` when the result file does not exist; ``--out`` when the ``.mat`` would
        replace the source; errors of the conversion or of :func:`model_export`.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> out = Path(tempfile.mkdtemp())
    >>> export_mat(source="configs/scalar.yaml", out=out / "scalar.mat").name
    'scalar.mat'
    >>> export_mat(source=out / "missing.h5")      # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: RESULT: no such result file: ...missing.h5
    """
    source = Path(source)
    named = out is not None and Path(out).suffix.lower() == ".mat"
    if source.suffix.lower() in (".yaml", ".yml"):
        cfg = load_config(source)
        target = (Path(out) if named else
                  Path(out or OUT_DIR) / f"{cfg.name}_models.mat")
        return _write_models(cfg, target, fmt="mat", design=design, note=note).path
    from ..io.matlab import export_result_mat

    if not source.exists():
        raise ConfigError(f"no such result file: {source}", key="RESULT")
    target = Path(out) if named else Path(out if out is not None else source.parent) / (
        source.stem + ".mat")
    check_targets([target])                                    # before anything is read
    if target.resolve() == source.resolve():
        raise ConfigError("the .mat file would replace the result file", key="--out")
    ensure_out_dir(target.parent)
    with result_lock(target):
        return export_result_mat(source, target)
