"""The remaining commands as public functions taking a config first (``ocm.verify(cfg)``).

Thin shells over :mod:`ocmsweep.workflows` (the functions the CLI calls): each accepts a
:class:`~ocmsweep.config.Config` or a YAML path as its first argument and, unless said
otherwise, writes nothing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Optional

__all__ = ["lyapunov", "verify", "transient", "flutter_suppression", "model_export"]


def lyapunov(config, *, jobs: int = 1):
    """Lyapunov bounds (Eqs. 8-14) beside the exact asymptotic intervals, per scenario.

    Parameters
    ----------
    config : Config, str or Path
        A config (or YAML path); its ``lyapunov`` section sets ``R`` and the ideal gains.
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
    """
    from ..workflows.lyapunov import lyapunov as run, lyapunov_config
    from .results import LyapunovStudy
    cfg = lyapunov_config(config)
    return LyapunovStudy(config=cfg, result=run(config=cfg, jobs=jobs))


def verify(config, *, jobs: int = 1, progress: Optional[Callable[[int, int], None]] = None):
    """Simulate both sides of each predicted boundary and classify (``verify`` section).

    Parameters
    ----------
    config : Config, str or Path
        A config with a ``verify`` section.
    jobs : int
        Worker processes (1: this process).
    progress : callable, optional
        ``progress(done, total)`` callback.

    Returns
    -------
    VerifyStudy
        ``result`` (cases, boundaries, ``n_failed``), ``summary()`` (the JSON of
        ``ocmsweep verify``), ``to_json(out_dir)``, a short ``repr``.

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> run = ocm.verify("configs/scalar_sim.yaml")   # doctest: +SKIP
    >>> run.result.n_failed                            # doctest: +SKIP
    0
    """
    from ..config.spec import Config, load_config
    from ..workflows.simulate import verify as run
    from .results import VerifyStudy
    cfg = config if isinstance(config, Config) else load_config(config)
    return VerifyStudy(config=cfg, result=run(config=config, jobs=jobs,
                                              progress=progress).result)


def transient(config, *, jobs: int = 1, progress: Optional[Callable[[int, int], None]] = None):
    """Transient metrics over the config's (tau, gamma_scale, nu) grid; nothing is written.

    Parameters
    ----------
    config : Config, str or Path
        A config with a ``transient`` section.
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
    from ..config.spec import Config, load_config
    from ..workflows.simulate import transient as run
    from .results import TransientStudy
    cfg = config if isinstance(config, Config) else load_config(config)
    out = run(config=cfg, jobs=jobs, write=False, plot=False, progress=progress)
    return TransientStudy(config=cfg, result=out.result)


def flutter_suppression(config, *, out_dir=None, simulate: bool = False, jobs: int = 2,
                        check: bool = True):
    """Flutter suppression on ``gtm_like`` (Sections IV.B-V): designs and exact ``nu_x`` set.

    Parameters
    ----------
    config : Config, str or Path
        A config with a ``suppression`` section.
    out_dir : str or Path, optional
        Also write ``<name>_suppression.h5`` there (default: write nothing).
    simulate : bool
        Also run Figs. 12-14 (``cases``: each with its ``dt`` and ``convergence``).
    jobs : int
        Worker processes for the runs.
    check : bool
        Repeat every run at half its step (the ``convergence`` of each case).

    Returns
    -------
    SuppressionRun
        JSON-ready ``summary`` and the written file (None when nothing was written).

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> run = ocm.flutter_suppression("configs/gtm_suppression.yaml")   # doctest: +SKIP
    >>> run.h5_path is None                                              # doctest: +SKIP
    True
    """
    from ..workflows.suppression import flutter_suppression as run
    kw = dict(simulate=simulate, jobs=jobs, check=check)
    if out_dir is None:
        return run(config=config, write=False, **kw)
    return run(config=config, out_dir=out_dir, write=True, **kw)


def model_export(config, *, fmt: str = "mat", out_dir="results") -> Path:
    """Write the config's model and (perturbed) plant as ``<out_dir>/<name>_models.<fmt>``.

    Parameters
    ----------
    config : Config, str or Path
        The config whose ``model`` and ``plant`` are written.
    fmt : {"mat", "npz", "h5"}
        File format (``mat`` is MATLAB v5).
    out_dir : str or Path
        Output directory (created if missing).

    Returns
    -------
    Path

    Examples
    --------
    >>> import ocmsweep as ocm, tempfile
    >>> ocm.model_export("configs/scalar.yaml", fmt="npz", out_dir=tempfile.mkdtemp()).name
    'scalar_models.npz'
    """
    from ..workflows.model_export import model_export as run
    return run(config=config, fmt=fmt, out_dir=out_dir)
