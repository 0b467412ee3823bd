"""Work and memory budgets of the time-domain commands, checked before any simulation runs.

The integration step of :func:`ocmsweep.core.simulate.simulate` follows from the loop's
time scale (Γ, γ scale, ν, x(0), command; :func:`~ocmsweep.core.simulate.default_step`)
unless ``dt`` is given.  :func:`check_run` learns that time scale from a probe of a few
steps (``dt = t_final / 4``, no delay, stopped after its first step), then estimates the
real run with :func:`ocmsweep.config.limits.simulation_estimate` and refuses it with one
line if it exceeds the config's ``limits`` (steps, delay buffer, memory).
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from ..config.base import RangeAxis
from ..config.limits import Resources, check_simulation, simulation_estimate
from ..config.simulation import merge_runs
from ..core.simulate import simulate
from ..errors import ConfigError, OcmSweepError

__all__ = ["check_run", "check_cases", "check_transient", "check_verify", "check_fixed_steps"]


def check_run(run, limits: Resources, *, batch: int = 1, tau: float | None = None,
              gamma_scale: float | None = None, check: bool = False) -> dict:
    """Refuse a resolved run (:class:`~ocmsweep.sweeps.simulation.ResolvedRun`) too big for
    ``limits``; return the estimate.

    Parameters
    ----------
    run : ResolvedRun
        The resolved simulation (``resolve_cases``, ``resolve_run``).
    limits : Resources
        The config's ``limits`` section.
    batch : int
        Members integrated together.
    tau, gamma_scale : float, optional
        Largest delay [s] / Γ factor of the batch (default: the run's own).
    check : bool
        The run is repeated at half its step (its convergence check): that run, with twice
        the steps and history, is the one bounded.

    Raises
    ------
    ConfigError
        ``<run key>.t_final`` / ``.tau``: the estimate and the limit; ``<run key>.dt``: a
        given step longer than ``t_final``.

    Examples
    --------
    >>> from ocmsweep.config.spec import load_config
    >>> from ocmsweep.sweeps.simulation import resolve_cases
    >>> cfg = load_config("configs/two_state_sim.yaml")              # doctest: +SKIP
    >>> check_run(resolve_cases(cfg)[3], cfg.resources)["n_steps"]      # doctest: +SKIP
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
        if step > t_final:
            raise ConfigError(f"dt = {step:g} s is longer than the run (t_final = {t_final:g} "
                              "s); the run would end at t = dt, past t_final",
                              key=f"{run.key}.dt")
    else:
        ts = _time_scale(run, kw, t_final)
        if ts is None:
            return {}
        step = min(float(kw.get("step_safety", 1.0)) / ts if ts > 0 else math.inf,
                   t_final / 100.0)
        why = f" (from the loop's time scale {ts:.3g} rad/s: Γ, gamma_scale, ν, x0)"
    step_key = "t_final" if why else "dt"
    if check:
        step /= 2
        why += " at half the step (the convergence check; --no-check skips it)"
    est = simulation_estimate(t_final=t_final, step=step, tau=tau, batch=batch,
                              n_state=run.plant.n_states + 2 * n, n_gain=n_gain, n_inputs=m,
                              record_every=int(kw.get("record_every", 1)),
                              command_channels=q)
    check_simulation(est, limits, key=run.key, batch=batch, why=why, step_key=step_key)
    return est


def check_cases(runs: list, limits: Resources, *, check: bool = False) -> None:
    """:func:`check_run` for every ``simulation`` case.

    Parameters
    ----------
    runs : list of ResolvedRun
    limits : Resources
    check : bool
        With the half-step convergence check (:func:`check_run`).
    """
    for run in runs:
        check_run(run, limits, check=check)


def check_transient(cfg, *, base_dir=None, check: bool = False) -> None:
    """Budget of a ``transient`` map: one batch member at the largest τ and Γ scale.

    Parameters
    ----------
    cfg : Config
        With a ``transient`` section (its grid size is checked by
        :func:`~ocmsweep.config.limits.check_config_size` first).
    base_dir : Path, optional
        Directory of the config (command files).
    check : bool
        With the half-step convergence check (:func:`check_run`).
    """
    from .simulation import resolve_run
    tr = cfg.transient
    if tr is None:
        return
    merged = merge_runs(cfg.simulation.defaults if cfg.simulation else None, tr.run)
    run = resolve_run(cfg, merged, name="transient", key="transient.run", base_dir=base_dir)
    check_run(run, cfg.resources, tau=_axis_max(tr.tau), gamma_scale=_axis_max(tr.gamma_scale),
              check=check)


def check_verify(cfg, *, base_dir=None, check: bool = False) -> None:
    """Budget of ``verify``: the verify run, with every amplitude × factor in one batch.

    Parameters
    ----------
    cfg : Config
    base_dir : Path, optional
        Directory of the config (command files).
    check : bool
        With the half-step convergence check (:func:`check_run`).
    """
    from .simulation import resolve_run
    vs = cfg.verify
    if vs is None:
        return
    merged = merge_runs(cfg.simulation.defaults if cfg.simulation else None, vs.run)
    run = resolve_run(cfg, merged, name="verify", key="verify.run", base_dir=base_dir)
    batch = max(len(vs.factors), vs.search.points) * len(vs.amplitudes)
    amp = max(abs(float(a)) for a in vs.amplitudes)        # the runs start at amplitude x x0
    x0 = run.kwargs.get("x0")
    if x0 is not None and amp != 1.0:
        run = dataclasses.replace(run, kwargs=dict(run.kwargs, x0=np.asarray(x0, float) * amp))
    check_run(run, cfg.resources, batch=batch, check=check)


def check_fixed_steps(*, t_final: float, dt: float, n_runs: int = 1, limits: Resources,
                      key: str, n_state: int = 2, n_gain: int = 2, n_inputs: int = 1,
                      record_every: int = 1) -> dict:
    """Refuse ``n_runs`` fixed-step simulations of ``t_final`` [s] at step ``dt`` [s] that
    exceed ``limits``; return the estimate.

    For loops whose step is given rather than learned (the flutter-suppression runs of
    Figs. 12-14: ``suppression.runs.t_final`` / ``dt``, run one after another).  Each run
    is ``ceil(t_final / dt)`` steps, checked against ``resources.max_simulation_steps``; its
    recorded history (``n_state`` + ``n_gain`` values per recorded step,
    :func:`~ocmsweep.config.limits.simulation_estimate`) against
    ``resources.max_memory_bytes``; the number of runs against ``resources.max_simulations``.

    Parameters
    ----------
    t_final : float
        Length of each run [s] (> 0).
    dt : float
        Integration step [s] (> 0, at most ``t_final``).
    n_runs : int
        Runs of that length (simulated one at a time).
    limits : Resources
        The config's ``limits`` section.
    key : str
        Config path of the runs (``suppression.runs``); errors name ``<key>.t_final``,
        ``<key>.dt``.
    n_state, n_gain, n_inputs : int
        Loop state size, adapted gain entries and inputs of one run (memory estimate).
    record_every : int
        Recording stride of the history.

    Returns
    -------
    dict
        :func:`~ocmsweep.config.limits.simulation_estimate` of one run (``step``,
        ``n_steps``, ``n_delay``, ``bytes``) plus ``n_runs`` and ``total_steps``.

    Raises
    ------
    ConfigError
        ``<key>.dt``: not a finite step > 0 or longer than ``t_final``; ``<key>.t_final``:
        not finite > 0; ``<key>.dt``: too many steps per run; ``<key>.t_final``: history
        over the memory limit; ``<key>``: more runs than ``resources.max_simulations``.

    Examples
    --------
    The paper's runs (30 s at 1 ms) pass; 600 s at 10 µs is 6e7 steps:

    >>> lim = Resources()
    >>> check_fixed_steps(t_final=30.0, dt=1e-3, n_runs=3, limits=lim,
    ...                   key="suppression.runs")["total_steps"]
    90000
    >>> check_fixed_steps(t_final=600.0, dt=1e-5, n_runs=3, limits=lim,
    ...                   key="suppression.runs")
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: suppression.runs.dt: t_final / step 1e-05 s ≈ 6e+07 integration steps exceeds resources.max_simulation_steps (1e+07)
    """
    t_final, dt = float(t_final), float(dt)
    if not (math.isfinite(t_final) and t_final > 0):
        raise ConfigError(f"must be a finite time > 0 [s], got {t_final:g}", key=f"{key}.t_final")
    if not (math.isfinite(dt) and dt > 0):
        raise ConfigError(f"must be a finite step > 0 [s], got {dt:g}", key=f"{key}.dt")
    if dt > t_final:
        raise ConfigError(f"dt = {dt:g} s is longer than the run (t_final = {t_final:g} s)",
                          key=f"{key}.dt")
    if n_runs > limits.max_simulations:
        raise ConfigError(f"{n_runs:.3g} runs exceeds resources.max_simulations "
                          f"({limits.max_simulations:.3g})", key=key)
    est = simulation_estimate(t_final=t_final, step=dt, n_state=n_state, n_gain=n_gain,
                              n_inputs=n_inputs, record_every=record_every)
    check_simulation(est, limits, key=key, step_key="dt")
    return dict(est, n_runs=int(n_runs), total_steps=int(n_runs) * int(est["n_steps"]))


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
