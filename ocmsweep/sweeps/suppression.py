"""The flutter-suppression runs (Figs. 12-14) on the parallel engine, each with its check.

Every run is made at its automatic step (:func:`ocmsweep.suppression.runs.case_step`) and at
half that step; the half-step run is reported and
:func:`ocmsweep.suppression.runs.with_convergence` compares it with the other.  The
adaptive runs take the gain-oscillation rate from the nominal run (b), so they start once
(b) is done (:func:`run_suppression_cases`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..suppression import runs as R
from ..suppression import servo as S
from .engine import Backend, run_chunks

__all__ = ["SuppressionCases", "run_suppression_cases"]


@dataclass(frozen=True)
class SuppressionCases:
    """The runs of ``flutter-suppression --simulate``.

    Attributes
    ----------
    cases : tuple of CaseResult
        The requested runs of :data:`ocmsweep.suppression.runs.CASE_NAMES`, in that order.
    readings : tuple of (str, CaseResult or None, str or None)
        Run (c) under each requested reading of the paper's ``Γ_x`` units, or why it was
        skipped (a converged run needs more steps than the budget).
    transient_map : TransientMap or None
        Run (c) over ``Γ_x`` scale × ``nu_x``; cells over the budget are NaN (not run).
    """

    cases: tuple
    readings: tuple = ()
    transient_map: R.TransientMap | None = None


def _case_worker(task, item):
    """One run (module level: pickled to the workers)."""
    design, reference, plant = task
    name, settings, dt = item
    return R.run_case(name, design, reference, plant, settings, dt=dt)


def run_suppression_cases(design: S.FlutterDesign, reference: S.ReferenceModel,
                          plant: S.AsePlant, settings: R.RunSettings = R.RunSettings(), *,
                          cases=R.CASE_NAMES, readings=(), map_gamma_scale=(), map_nu_x=(),
                          backend: Backend = Backend("loky", jobs=1),
                          max_steps: int = 10_000_000) -> SuppressionCases:
    """The runs of Figs. 12-14 (and optional readings and map), each checked by step halving.

    Phase 1 runs (a) and (b) at their steps; phase 2 the adaptive runs, each at the step
    set by its gain-oscillation rate along run (b) (:func:`R.nominal_sigma`,
    :func:`R.case_step`; unless ``settings.dt`` fixes the step), together with every
    half-step check, longest first.  Runs are spread over ``backend`` (one task per run and
    step).

    Parameters
    ----------
    design, reference, plant
        As in :func:`ocmsweep.suppression.runs.run_case`.
    settings : RunSettings
        Common settings (``check=False`` skips the half-step runs).
    cases : sequence of str
        Names from :data:`~ocmsweep.suppression.runs.CASE_NAMES`.
    readings : sequence of str
        Keys of :data:`~ocmsweep.suppression.runs.GAMMA_READINGS` to run (c) under.
    map_gamma_scale, map_nu_x : sequence of float
        Axes of a transient map of run (c) (both empty: none).
    backend : Backend
        Where the runs go (``jobs`` processes).
    max_steps : int
        Budget: integration steps of one run (with the check: at dt and dt/2, 3 t_final/dt).

    Returns
    -------
    SuppressionCases

    Raises
    ------
    ConfigError
        A run needs more than ``max_steps`` steps (key ``resources.max_simulation_steps``),
        naming the run; nothing has run then.

    Examples
    --------
    >>> out = run_suppression_cases(design, ref, plant, backend=Backend("loky", jobs=2))
    ...                                                          # doctest: +SKIP
    >>> [c.convergence.converged for c in out.cases]             # doctest: +SKIP
    [True, True, True]
    """
    task = (design, reference, plant)
    fixed = settings.dt is not None
    def steps(st, dt):
        return int(np.ceil(st.t_final / dt - 1e-9)) * (3 if st.check else 1)

    def budget(name, st, dt):
        n = steps(st, dt)
        if n > max_steps:
            raise ConfigError(f"run {name!r} needs {n:,} integration steps (dt = {dt:.3g} s"
                              f"{' and dt/2' if st.check else ''}), more than "
                              f"{max_steps:,}; raise the limit or set suppression.runs.dt",
                              key="resources.max_simulation_steps")

    def run(items):
        """``{key: CaseResult}`` of ``{key: (name, settings, dt)}``, longest runs first."""
        keys = sorted(items, key=lambda k: -items[k][1].t_final / items[k][2])
        res = run_chunks(_case_worker, task, [items[k] for k in keys], backend=backend,
                         chunk_size=1)
        return dict(zip(keys, res))

    def paired(res, key):
        """The run at dt/2 reported with its check against dt (or the run alone)."""
        return R.with_convergence(res[key, "dt/2"], res[key, "dt"]) if settings.check \
            else res[key, "dt"]

    want = [c for c in R.CASE_NAMES if c in cases]
    first = [c for c in want if c != "adaptive"]
    if "adaptive" in want or readings or len(map_gamma_scale):
        if "nominal_flutter" not in first:
            first.append("nominal_flutter")           # the pilot of the adaptive runs
    step = {c: settings.dt if fixed else R.case_step(c, design, reference, plant, settings)
            for c in first}
    for c in first:
        budget(c, settings, step[c])
    res = run({((c,), "dt"): (c, settings, step[c]) for c in first})
    pilot = res.get((("nominal_flutter",), "dt"))       # (b) at its step
    system = S.flutter_loop_system(design, reference, plant, nu_x=settings.nu_x,
                                   gamma_x=np.zeros(design.plant.model.n_states + 1))

    def adaptive_dt(st):
        if fixed:
            return st.dt
        sigma = 0.0
        if pilot is not None and pilot.run is not None:
            sigma = R.nominal_sigma(pilot.run, system, R.case_gamma_x(design.plant, st))
        return R.case_step("adaptive", design, reference, plant, st, sigma=sigma)

    # the readings and map cells a run within the budget allows are run, the others skipped
    optional = ([("reading", r, dataclasses.replace(settings, reading=r)) for r in readings]
                + [("map", (float(g), float(nu)),
                    dataclasses.replace(settings, gamma_scale=float(g), nu_x=float(nu)))
                   for g in map_gamma_scale for nu in map_nu_x])
    runs2 = [(("main",), settings)] if "adaptive" in want else []
    skipped = {}
    if runs2:
        budget("adaptive", settings, adaptive_dt(settings))
    for kind, key, st in optional:
        dt = adaptive_dt(st)
        if steps(st, dt) > max_steps:
            skipped[(kind, key)] = (f"needs {steps(st, dt):,} steps (dt = {dt:.3g} s), more "
                                    f"than resources.max_simulation_steps = {max_steps:,}")
            continue
        runs2.append(((kind, key), st))
    items2 = {}
    for key, st in runs2:
        dt = adaptive_dt(st)
        items2[key, "dt"] = ("adaptive", st, dt)
        if st.check:
            items2[key, "dt/2"] = ("adaptive", st, dt / 2)
    if settings.check:                                  # the checks of phase 1
        items2.update({((c,), "dt/2"): (c, settings, step[c] / 2) for c in first})
    res2 = run(items2) if items2 else {}
    res.update(res2)
    done = {c: paired(res, (c,)) for c in first}
    nominal = done.get("nominal_flutter")
    if "adaptive" in want:
        done["adaptive"] = paired(res, ("main",))
    got = {key: paired(res, key) for key, _ in runs2 if key != ("main",)}
    reads = tuple((r, got.get(("reading", r)), skipped.get(("reading", r)))
                  for r in readings)
    tmap = None
    if len(map_gamma_scale) and len(map_nu_x):
        gs, nus = np.asarray(map_gamma_scale, float), np.asarray(map_nu_x, float)
        cells = [got.get(("map", (float(g), float(nu)))) for g in gs for nu in nus]
        rms = np.array([np.nan if c is None else (np.inf if c.diverged else c.accel_rms)
                        for c in cells])
        tmap = R.TransientMap(gamma_scale=gs, nu_x=nus,
                              accel_rms=rms.reshape(gs.size, nus.size),
                              diverged=np.array([c is not None and c.diverged
                                                 for c in cells]).reshape(gs.size, nus.size),
                              reference_rms=float(nominal.accel_rms),
                              converged=None if not settings.check else np.array(
                                  [c is not None and c.convergence.converged
                                   for c in cells]).reshape(gs.size, nus.size))
    return SuppressionCases(cases=tuple(done[c] for c in want), readings=reads,
                            transient_map=tmap)
