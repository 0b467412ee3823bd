"""``ocmsweep model export`` / ``ocmsweep export``: models, designs and results for MATLAB."""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Optional

from ..defaults import OUT_DIR
from ..config.spec import Config, load_config, resolve_named_models
from ..errors import ConfigError
from ..io.hdf5 import atomic_path, check_targets, ensure_out_dir
from ..models.linear_model import perturb
from ..models.files import NamedModel, write_model
from ..sweeps.lock import result_lock

__all__ = ["model_export", "config_design", "export_mat"]

_SUFFIX = {"mat": ".mat", "npz": ".npz", "h5": ".h5"}


def model_export(*, config, fmt: str = "mat", out_dir=OUT_DIR, design: Optional[bool] = None,
                 note: Optional[Callable[[str], None]] = None) -> Path:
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
    Path
        ``<out_dir>/<name>_models.<fmt>``.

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
    >>> path = model_export(config="configs/two_state.yaml", out_dir=tempfile.mkdtemp())
    >>> path.name
    'two_state_models.mat'
    >>> m = scipy.io.loadmat(path)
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


def _write_models(cfg, path: Path, *, fmt: str, design, note) -> Path:
    """Write the models (and design) of ``cfg`` to exactly ``path``: checked before any work,
    written atomically under the result lock."""
    check_targets([path])                                      # before any work
    named_model, named_plant = resolve_named_models(cfg)
    plant = NamedModel(model=perturb(named_plant.model, **cfg.plant.perturbation.model_dump()),
                       state_names=named_plant.state_names, input_names=named_plant.input_names,
                       output_names=named_plant.output_names)
    extra = None
    if design or design is None:
        from ..errors import OcmSweepError
        from ..io.matlab import design_variables

        try:
            extra = design_variables(*config_design(cfg))
        except OcmSweepError as exc:
            if design:
                raise
            if note is not None:
                note(f"no design written ({exc})")
    ensure_out_dir(path.parent)
    with result_lock(path), atomic_path(path) as tmp:          # one writer per result
        tmp_fmt = tmp.with_suffix(_SUFFIX[fmt])
        try:
            write_model({"model": named_model, "plant": plant}, tmp_fmt, fmt=fmt, extra=extra)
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
        return _write_models(cfg, target, fmt="mat", design=design, note=note)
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
