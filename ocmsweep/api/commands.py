"""The remaining commands as public functions (``ocm.verify(cfg)``, ``ocm.lyapunov(m)``).

Thin shells over :mod:`ocmsweep.workflows` (the functions the CLI calls): each takes the
model forms of :func:`ocmsweep.region` (python-control ``StateSpace``,
:class:`~ocmsweep.models.LinearModel`, ``(A, B, C[, D])`` tuple, a generator of
:mod:`ocmsweep.models`) with the section it needs as a keyword, or a whole config
(:class:`~ocmsweep.config.Config`, YAML path or mapping), through the one coercion
:func:`~ocmsweep.api.configure.coerce_config`; unless said otherwise, nothing is written.
"""

from __future__ import annotations

import os
from typing import Callable, Optional

from ..defaults import API_JOBS, JOBS, OUT_DIR
from ..workflows.model_export import ModelExport
from .configure import coerce_config, design_section, suggest_keywords

__all__ = ["lyapunov", "verify", "transient", "flutter_suppression", "model_export",
           "ModelExport"]


def _config(model, *, name, plant, perturbation, design, required=(), **sections):
    """``(what to run, Config)``: a YAML path is run as it is (so relative files resolve
    there); a ``required`` section missing beside a model is the schema's default (``{}``)."""
    given = {"plant": plant, "perturbation": perturbation, **design, **sections}
    build = {k: ({} if v is None and k in required else v) for k, v in sections.items()}
    cfg = coerce_config(model, name=name, given=given, plant=plant, perturbation=perturbation,
                        design=design, **build)
    return (model if isinstance(model, (str, os.PathLike)) else cfg), cfg


@suggest_keywords
def lyapunov(model, *, plant=None, perturbation: Optional[dict] = None,
             sweep: Optional[dict] = None, lqr: Optional[dict] = None,
             kalman: Optional[dict] = None, lyapunov_Q=None, reference_A=None,
             adapt_y: Optional[bool] = None, adapt_mask=None, norm: Optional[dict] = None,
             lyapunov: Optional[dict] = None, name: str = "lyapunov", jobs: int = API_JOBS):
    """Lyapunov bounds (Eqs. 8-14) beside the exact asymptotic intervals, per scenario.

    Parameters
    ----------
    model : control.StateSpace, LinearModel, tuple, BuiltinModel, Config, str or dict
        The controller's model, or a whole config (see :func:`ocmsweep.region`).
    plant : same model forms, optional
        The true plant (default: the model).
    perturbation : dict, optional
        ``delta_A`` … ``delta_D`` applied to the plant.
    sweep : dict, optional
        ``delta_*`` and ``rho`` axes (one scenario each; the ν grid is not evaluated).
    lqr, kalman, lyapunov_Q, reference_A, adapt_y, adapt_mask
        The design, as :func:`ocmsweep.region`.
    norm : dict, optional
        As :func:`ocmsweep.region`.
    lyapunov : dict, optional
        ``{"R": ..., "ideal": "observer" | "plant"}`` (the ``lyapunov`` section).
    name : str
        Name of the study.
    jobs : int
        Worker processes for the scenarios (1: this process).

    Returns
    -------
    LyapunovStudy
        ``scenarios[i].lyapunov`` holds the bounds, ``scenarios[i].nu_diagonal_stable`` the
        exact intervals (the (nu_x, nu_y) grid is not evaluated); ``summary()`` is the JSON
        of ``ocmsweep lyapunov``.

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> res = ocm.lyapunov("configs/scalar.yaml")
    >>> res.scenarios[0].lyapunov.corrected.feasible
    True
    >>> ocm.lyapunov(([[1.0]], [[-3.0]], [[1.0]])).scenarios[0].lyapunov.corrected.feasible
    True
    """
    design = design_section(lqr=lqr, kalman=kalman, lyapunov_Q=lyapunov_Q,
                            reference_A=reference_A, adapt_y=adapt_y, adapt_mask=adapt_mask)
    config, cfg = _config(model, name=name, plant=plant, perturbation=perturbation, design=design,
                          sweep=sweep, norm=norm, lyapunov=lyapunov)
    from ..workflows.lyapunov import lyapunov as run, lyapunov_config
    from .results import LyapunovStudy
    cfg = lyapunov_config(cfg)
    return LyapunovStudy(config=cfg, result=run(config=cfg, jobs=jobs))


@suggest_keywords
def verify(model, *, verify: Optional[dict] = None, plant=None,
           perturbation: Optional[dict] = None, sweep: Optional[dict] = None,
           lqr: Optional[dict] = None, kalman: Optional[dict] = None, lyapunov_Q=None,
           reference_A=None, adapt_y: Optional[bool] = None, adapt_mask=None,
           name: str = "verify", jobs: int = API_JOBS,
           progress: Optional[Callable[[int, int], None]] = None, check: bool = True):
    """Simulate both sides of each predicted boundary and classify (``verify`` section).

    Parameters
    ----------
    model : control.StateSpace, LinearModel, tuple, BuiltinModel, Config, str or dict
        The controller's model (then ``verify`` is required), or a config with a ``verify``
        section.
    verify : dict, optional
        The ``verify`` section (``run``, ``tau_at_nu``, ``factors``, ``search``, ...).
    plant : same model forms, optional
        The true plant (default: the model).
    perturbation : dict, optional
        ``delta_A`` … ``delta_D`` applied to the plant.
    sweep : dict, optional
        The ``sweep`` section (the ``nu_x`` axis on which the ν boundaries are found).
    lqr, kalman, lyapunov_Q, reference_A, adapt_y, adapt_mask
        The design, as :func:`ocmsweep.region`.
    name : str
        Name of the run.
    jobs : int
        Worker processes (1: this process).
    progress : callable, optional
        ``progress(done, total)`` callback.
    check : bool
        Run each comparison also at half its step and report each case's ``convergence``
        (``False``: as ``--no-check``).

    Returns
    -------
    VerifyStudy
        ``result`` (cases, boundaries, ``n_failed``), ``summary()`` (the JSON of
        ``ocmsweep verify``), ``to_xarray()``, ``save(path)`` (HDF5), ``to_mat(path)``,
        ``to_json(out_dir)``, a short ``repr``.

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> run = ocm.verify("configs/scalar_sim.yaml")   # doctest: +SKIP
    >>> run.result.n_failed                            # doctest: +SKIP
    0
    """
    design = design_section(lqr=lqr, kalman=kalman, lyapunov_Q=lyapunov_Q,
                            reference_A=reference_A, adapt_y=adapt_y, adapt_mask=adapt_mask)
    config, cfg = _config(model, name=name, plant=plant, perturbation=perturbation, design=design,
                          sweep=sweep, verify=verify)
    from ..workflows.simulate import verify as run
    from .results import VerifyStudy
    return VerifyStudy(config=cfg, result=run(config=config, jobs=jobs, progress=progress,
                                              check=check).result)


@suggest_keywords
def transient(model, *, transient: Optional[dict] = None, plant=None,
              perturbation: Optional[dict] = None, lqr: Optional[dict] = None,
              kalman: Optional[dict] = None, lyapunov_Q=None, reference_A=None,
              adapt_y: Optional[bool] = None, adapt_mask=None, name: str = "transient",
              jobs: int = API_JOBS, progress: Optional[Callable[[int, int], None]] = None):
    """Transient metrics over the config's (tau, gamma_scale, nu) grid; nothing is written.

    Parameters
    ----------
    model : control.StateSpace, LinearModel, tuple, BuiltinModel, Config, str or dict
        The controller's model (then ``transient`` is required), or a config with a
        ``transient`` section.
    transient : dict, optional
        The ``transient`` section (``run``, ``nu``, ``gamma_scale``, ``tau`` axes, ...).
    plant : same model forms, optional
        The true plant (default: the model).
    perturbation : dict, optional
        ``delta_A`` … ``delta_D`` applied to the plant.
    lqr, kalman, lyapunov_Q, reference_A, adapt_y, adapt_mask
        The design, as :func:`ocmsweep.region`.
    name : str
        Name of the run.
    jobs : int
        Worker processes for the simulation batches (1: this process).
    progress : callable, optional
        ``progress(done, total)`` callback.

    Returns
    -------
    TransientStudy
        ``result`` (metrics over the grid), ``summary()`` (the JSON of ``ocmsweep
        transient``), ``to_xarray()``, ``plot()``, ``save(path)``.

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> run = ocm.transient("configs/two_state_transient.yaml")   # doctest: +SKIP
    >>> sorted(run.result.metrics)[:2]                             # doctest: +SKIP
    ['control_activity', 'diverged']
    """
    design = design_section(lqr=lqr, kalman=kalman, lyapunov_Q=lyapunov_Q,
                            reference_A=reference_A, adapt_y=adapt_y, adapt_mask=adapt_mask)
    config, cfg = _config(model, name=name, plant=plant, perturbation=perturbation, design=design,
                          transient=transient)
    from ..workflows.simulate import transient as run
    from .results import TransientStudy
    out = run(config=cfg, jobs=jobs, write=False, plot=False, progress=progress)
    return TransientStudy(config=cfg, result=out.result)


@suggest_keywords
def flutter_suppression(model, *, plant=None, perturbation: Optional[dict] = None,
                        suppression: Optional[dict] = None, name: str = "suppression",
                        out_dir=None, simulate: bool = False, jobs: int = JOBS,
                        check: bool = True):
    """Flutter suppression on ``gtm_like`` (Sections IV.B-V): designs and exact ``nu_x`` set.

    Parameters
    ----------
    model : BuiltinModel, Config, str or dict
        The reference model :func:`ocmsweep.models.gtm_like` (then ``plant`` is required),
        or a config with a ``suppression`` section.
    plant : BuiltinModel, optional
        The flutter plant :func:`ocmsweep.models.gtm_like` at its flight condition.
    perturbation : dict, optional
        ``delta_A``, ``delta_B`` applied to the plant.
    suppression : dict, optional
        The ``suppression`` section (``reference_mach``, ``weights``, ``nu_x``, ``runs``);
        default the schema's.
    name : str
        Name of the study (file names).
    out_dir : str or Path, optional
        Also write what ``ocmsweep flutter-suppression`` writes there:
        ``<name>_suppression.h5`` and, with ``simulate``, ``<name>_suppression_runs.h5``
        and the PNGs of Figs. 12-14 (default: write nothing; ``study.save(path)`` later).
    simulate : bool
        Also run Figs. 12-14 (each run with its ``dt`` and ``convergence``).
    jobs : int
        Worker processes for the runs.
    check : bool
        Repeat every run at half its step (the ``convergence`` of each run).

    Returns
    -------
    SuppressionStudy
        ``nu_x_stable``, ``spectral_abscissa``, ``cases`` (the runs), ``to_xarray()``,
        ``plot(kind)`` (Figs. 12-14), ``save(path)``, ``summary()`` (the CLI's JSON; the runs
        under ``runs``), ``to_mat(path)``.

    Examples
    --------
    About 10 s without the runs, 30-100 s with them (so not run as a doctest):

    >>> import ocmsweep as ocm
    >>> s = ocm.flutter_suppression("configs/gtm_suppression.yaml", simulate=True)
    ...                                                                  # doctest: +SKIP
    >>> s.nu_x_stable                                                    # doctest: +SKIP
    [(5.733686298861531, inf)]
    >>> s.to_xarray().accel_rms.sel(run="adaptive").item()               # doctest: +SKIP
    0.00413...
    >>> fig = s.plot("fig14")                                            # doctest: +SKIP
    """
    config, cfg = _config(model, name=name, plant=plant, perturbation=perturbation, design={},
                          suppression=suppression, required=("suppression",))
    from ..workflows.suppression import flutter_suppression as run
    from .suppression import SuppressionStudy
    kw = dict(simulate=simulate, jobs=jobs, check=check)
    out = (run(config=cfg, write=False, **kw) if out_dir is None
           else run(config=cfg, out_dir=out_dir, write=True, **kw))
    return SuppressionStudy(config=cfg, result=out.result)


@suggest_keywords
def model_export(model, *, plant=None, perturbation: Optional[dict] = None,
                 lqr: Optional[dict] = None, kalman: Optional[dict] = None, lyapunov_Q=None,
                 reference_A=None, adapt_y: Optional[bool] = None, adapt_mask=None,
                 name: str = "model", fmt: str = "mat", out_dir=OUT_DIR) -> ModelExport:
    """Write the model and (perturbed) plant as ``<out_dir>/<name>_models.<fmt>``.

    Parameters
    ----------
    model : control.StateSpace, LinearModel, tuple, BuiltinModel, Config, str or dict
        The model written, or the config whose ``model`` and ``plant`` are written.
    plant : same model forms, optional
        The true plant (default: the model).
    perturbation : dict, optional
        ``delta_A`` … ``delta_D`` applied to the plant.
    lqr, kalman, lyapunov_Q, reference_A, adapt_y, adapt_mask
        The design written beside the models, as :func:`ocmsweep.region`.
    name : str
        Name in the file name (a config's own ``name`` otherwise).
    fmt : {"mat", "npz", "h5"}
        File format (``mat`` is MATLAB v5).
    out_dir : str or Path
        Output directory (created if missing).

    Returns
    -------
    ModelExport
        ``path`` (the result is also a path: ``np.load(result)``), ``format``, ``model``,
        ``plant`` (with the perturbation; ``.model.to_statespace()``), ``design`` (the
        arrays written), ``variables``, ``summary()``, ``save(path)``, ``to_mat(path)``.

    Examples
    --------
    >>> import ocmsweep as ocm, tempfile, numpy as np
    >>> e = ocm.model_export("configs/scalar.yaml", fmt="npz", out_dir=tempfile.mkdtemp())
    >>> e.path.name, e.plant.model.n_states, np.load(e)["design_K_lqr"].round(4)
    ('scalar_models.npz', 1, array([[1.3874]]))
    """
    design = design_section(lqr=lqr, kalman=kalman, lyapunov_Q=lyapunov_Q,
                            reference_A=reference_A, adapt_y=adapt_y, adapt_mask=adapt_mask)
    config, cfg = _config(model, name=name, plant=plant, perturbation=perturbation, design=design)
    from ..workflows.model_export import model_export as run
    return run(config=config, fmt=fmt, out_dir=out_dir)
