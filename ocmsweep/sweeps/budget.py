"""Work and memory budgets of the time-domain commands, checked before any simulation runs.

The integration step of :func:`ocmsweep.core.simulate.simulate` follows from the loop's
time scale (Γ, γ scale, ν, x(0), command; :func:`~ocmsweep.core.simulate.default_step`)
unless ``dt`` is given.  :func:`check_run` learns that time scale from a probe of a few
steps (``dt = t_final / 4``, no delay, stopped after its first step), then estimates the
real run with :func:`ocmsweep.config.limits.simulation_estimate` and refuses it with one
line if it exceeds the config's ``limits`` (steps, delay buffer, memory).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..config.base import RangeAxis
from ..config.limits import Limits, check_simulation, simulation_estimate
from ..config.simulation import merge_runs
from ..core.simulate import simulate
from ..errors import OcmSweepError

__all__ = ["check_run", "check_cases", "check_transient", "check_verify"]


def check_run(run, limits: Limits, *, batch: int = 1, tau: float | None = None,
              gamma_scale: float | None = None) -> dict:
    """Refuse a resolved run (:class:`~ocmsweep.sweeps.simulation.ResolvedRun`) too big for
    ``limits``; return the estimate.

    Parameters
    ----------
    run : ResolvedRun
        The resolved simulation (``resolve_cases``, ``resolve_run``).
    limits : Limits
        The config's ``limits`` section.
    batch : int
        Members integrated together.
    tau, gamma_scale : float, optional
        Largest delay [s] / Γ factor of the batch (default: the run's own).

    Raises
    ------
    ConfigError
        ``<run key>.t_final`` / ``.tau``: the estimate and the limit.

    Examples
    --------
    >>> from ocmsweep.config.spec import load_config
    >>> from ocmsweep.sweeps.simulation import resolve_cases
    >>> cfg = load_config("configs/two_state_sim.yaml")              # doctest: +SKIP
    >>> check_run(resolve_cases(cfg)[3], cfg.limits)["n_steps"]      # doctest: +SKIP
    26386
    """
    kw = dict(run.kwargs)
    t_final = float(kw["t_final"])
    tau = float(kw["delay"] if tau is None else tau)
    if gamma_scale is not None:
        kw["gamma_scale"] = float(gamma_scale)
    mdl = run.design.model
    n, m, p = mdl.n_states, mdl.n_inputs, mdl.n_outputs
    adapt_y = kw.get("adapt_y", True)
    n_gain = (2 if adapt_y else 1) * m * (max(n, p) if adapt_y else n)
    cmd = kw.get("command")
    q = cmd.n_channels if cmd is not None else 0
    why = ""
    if kw.get("dt") is not None:
        step = float(kw["dt"])
    else:
        ts = _time_scale(run, kw, t_final)
        if ts is None:
            return {}
        step = min(float(kw.get("step_safety", 1.0)) / ts if ts > 0 else math.inf,
                   t_final / 100.0)
        why = f" (from the loop's time scale {ts:.3g} rad/s: Γ, gamma_scale, ν, x0)"
    est = simulation_estimate(t_final=t_final, step=step, tau=tau, batch=batch,
                              n_state=run.plant.n_states + 2 * n, n_gain=n_gain, n_inputs=m,
                              record_every=int(kw.get("record_every", 1)),
                              command_channels=q)
    check_simulation(est, limits, key=run.key, batch=batch, why=why,
                     step_key="t_final" if why else "dt")
    return est


def check_cases(runs: list, limits: Limits) -> None:
    """:func:`check_run` for every ``simulation`` case.

    Parameters
    ----------
    runs : list of ResolvedRun
    limits : Limits
    """
    for run in runs:
        check_run(run, limits)


def check_transient(cfg, *, base_dir=None) -> None:
    """Budget of a ``transient`` map: one batch member at the largest τ and Γ scale.

    Parameters
    ----------
    cfg : Config
        With a ``transient`` section (its grid size is checked by
        :func:`~ocmsweep.config.limits.check_config_size` first).
    base_dir : Path, optional
        Directory of the config (command files).
    """
    from .simulation import resolve_run
    tr = cfg.transient
    if tr is None:
        return
    merged = merge_runs(cfg.simulation.defaults if cfg.simulation else None, tr.run)
    run = resolve_run(cfg, merged, name="transient", key="transient.run", base_dir=base_dir)
    check_run(run, cfg.limits, tau=_axis_max(tr.tau), gamma_scale=_axis_max(tr.gamma_scale))


def check_verify(cfg, *, base_dir=None) -> None:
    """Budget of ``verify``: the verify run, with every amplitude × factor in one batch.

    Parameters
    ----------
    cfg : Config
    base_dir : Path, optional
        Directory of the config (command files).
    """
    from .simulation import resolve_run
    vs = cfg.verify
    if vs is None:
        return
    merged = merge_runs(cfg.simulation.defaults if cfg.simulation else None, vs.run)
    run = resolve_run(cfg, merged, name="verify", key="verify.run", base_dir=base_dir)
    batch = max(len(vs.factors), vs.search.points) * len(vs.amplitudes)
    check_run(run, cfg.limits, batch=batch)


# ---- private helpers -------------------------------------------------------------------------


def _time_scale(run, kw, t_final):
    """The loop's time scale [rad/s] from a probe stopped after its first step."""
    probe = dict(kw, t_final=t_final, dt=t_final / 4.0, delay=0.0, record_every=1,
                 divergence_threshold=1e-300)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            res = simulate(run.design, run.plant, **probe)
    except (OcmSweepError, ValueError, ArithmeticError, np.linalg.LinAlgError):
        return None                  # the real run reports its own error
    ts = getattr(res, "time_scale", None)
    if ts is None:
        return None
    ts = float(ts)
    return ts if not math.isnan(ts) else None


def _axis_max(spec) -> float:
    """Largest value of an axis spec, without building a range axis."""
    if isinstance(spec, RangeAxis):
        return float(max(spec.log if spec.log is not None else spec.linear))
    return float(np.max(np.asarray(spec, dtype=float)))
