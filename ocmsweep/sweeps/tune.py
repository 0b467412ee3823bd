"""``tune``: choose ν with worst-case guarantees over a box of plant perturbations.

The config's ``tune:`` section gives the box (:class:`ocmsweep.core.robust.PerturbationBox`),
the candidate ν and the objective.  :func:`run_tune` computes, with one OCM design on the
model (the controller does not know the true plant):

1. the robust stable set of ν with the worst ``δ`` at each end
   (:func:`ocmsweep.core.robust.robust_s_intervals`);
2. at every candidate ν of the robust set, the worst-case delay margin (Eq. 22) and the
   worst-case tracking measure (:func:`ocmsweep.core.robust.tracking_h2`), each by
   :func:`ocmsweep.core.robust.worst_case`; the candidates run in parallel on the sweep
   engine (one item per candidate);
3. the recommendation (the best ν for the objective that meets ``require``; for the delay
   margin refined between the candidates), the Pareto front of worst-case t_d against
   tracking, and, with ``tune.check``, the adaptive law simulated at finite Γ at the
   recommended ν on the worst-case plant (:func:`ocmsweep.sweeps.simulation.run_cases`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from scipy.optimize import minimize_scalar

from ..defaults import JOBS
from ..config.base import Perturbation
from ..config.simulation import merge_runs
from ..config.spec import Config, config_to_yaml
from ..config.tune import tune_nu_values
from ..core.ocm import OcmDesign, design_ocm
from ..core.robust import (PerturbationBox, RobustProblem, RobustSet, robust_s_intervals,
                           s_intervals_to_nu, s_to_nu, nu_to_s, tracking_h2, worst_case)
from ..core.stability import in_intervals
from ..errors import ConfigError, OcmSweepError
from ..models.linear_model import perturb
from .budget import check_run
from .engine import Backend, run_chunks
from .region import build_region_task

__all__ = ["TuneTask", "CandidateResult", "TuneBoundary", "TuneChoice", "TuneRequirement",
           "TuneVerification", "TuneResult", "build_tune_task", "evaluate_candidate",
           "run_tune", "task_design"]


@dataclass(frozen=True)
class TuneTask:
    """Everything a candidate evaluation needs (explicit, picklable for the workers)."""

    problem: RobustProblem
    robust_s: np.ndarray
    candidate_grid: int
    candidate_starts: int
    nominal: dict


@dataclass(frozen=True)
class CandidateResult:
    """Worst cases over the box at one candidate ν.

    Attributes
    ----------
    nu, s : float
        The candidate [-] and its ``s = 1/nu_x + 1/nu_y`` (Eq. 17).
    robust_stable : bool
        Whether ``s`` lies in the robust stable set.
    delay_margin : float
        Worst-case t_d [s] over the box (0 outside the robust set; inf: any delay).
    delay_delta : dict
        The ``δ`` where it is attained (outside the robust set: a ``δ`` that destabilises).
    delay_source : str
        ``vertex``, ``grid``, ``refined`` or ``unstable``.
    tracking : float
        Worst-case relative H2 tracking error [-] (inf outside the robust set).
    tracking_delta : dict
    tracking_nominal : float
        The same measure on the nominal plant (``plant.perturbation``; inf if unstable).
    n_evaluations : int
    """

    nu: float
    s: float
    robust_stable: bool
    delay_margin: float
    delay_delta: dict
    delay_source: str
    tracking: float
    tracking_delta: dict
    tracking_nominal: float
    n_evaluations: int


@dataclass(frozen=True)
class TuneBoundary:
    """An end of the robust stable set of ν, with the worst ``δ`` that sets it.

    Attributes
    ----------
    nu : float
        The end [-]: the exact stability boundary of A_cl∞ (Eq. 18) at ``worst_delta``.
    s : float
        The same end in ``s`` [-].
    side : {"lower", "upper"}
        Lower or upper end of its ν interval.
    worst_delta : dict
    source : str
        ``vertex``, ``grid``, ``refined`` or ``audit``: which stage of the search found it.
    nu_vertices, nu_coarse_grid, nu_grid : float
        The end found by the vertices alone, by the coarse grid, by the full grid (before
        refinement); NaN where that stage saw no such end.
    """

    nu: float
    s: float
    side: str
    worst_delta: dict
    source: str
    nu_vertices: float
    nu_coarse_grid: float
    nu_grid: float


@dataclass(frozen=True)
class TuneChoice:
    """The recommended ν and its worst cases.

    Attributes
    ----------
    nu, s : float
    delay_margin : float
        Worst-case t_d [s].
    worst_delta : dict
        The ``δ`` of the worst delay margin.
    tracking : float
        Worst-case relative H2 tracking error [-].
    tracking_delta : dict
    refined : bool
        Whether ν was refined between the candidates (objective ``delay_margin``; bounded
        golden-section search in log ν, reported to 4 significant digits).
    worst_abscissa : float
        Largest spectral abscissa of A_cl∞ (Eq. 18) over the box [1/s] (the slowest decay
        rate; sampled like the delay margin), NaN until computed.
    abscissa_delta : dict
        Where it is attained.
    boundary_ratio : float
        Distance to the nearest end of the robust stable set in ν, as the ratio
        ``min(ν / ν_end, ν_end / ν)`` [-] (1: on the boundary; inf: no finite end).
    """

    nu: float
    s: float
    delay_margin: float
    worst_delta: dict
    tracking: float
    tracking_delta: dict
    refined: bool
    worst_abscissa: float = float("nan")
    abscissa_delta: dict = field(default_factory=dict)
    boundary_ratio: float = float("inf")


@dataclass(frozen=True)
class TuneRequirement:
    """``tune.require`` and whether the recommendation meets it.

    Attributes
    ----------
    delay_margin, tracking : float or None
        The required worst-case t_d ≥ [s] / tracking ≤ [-] (None: not required).
    satisfied : bool
        Whether some ν meets every requirement (then the recommendation does).
    n_satisfying : int
        Candidates meeting every requirement.
    message : str
        One sentence for the engineer (what is met, or why nothing is).
    """

    delay_margin: Optional[float]
    tracking: Optional[float]
    satisfied: bool
    n_satisfying: int
    message: str


@dataclass(frozen=True)
class TuneVerification:
    """The adaptive law simulated at finite Γ at the recommended ν on the worst-case plant.

    Attributes
    ----------
    nu : float
    worst_delta : dict
    tau : float
        Input delay of the run [s].
    predicted_abscissa : float
        Spectral abscissa of A_cl∞ (Eq. 18) there [1/s] (the Γ → ∞ prediction).
    predicted_stable : bool
        ``tau`` below the predicted worst-case delay margin.
    growth_rate : float
        Measured growth rate of the run [1/s] (Eqs. 1-7 at finite Γ).
    diverged : bool
    measured_stable : bool
        ``growth_rate <= 0`` and not diverged.
    verdict : str
        ``agrees`` or ``disagrees``.
    t_final : float
        Run length [s].
    """

    nu: float
    worst_delta: dict
    tau: float
    predicted_abscissa: float
    predicted_stable: bool
    growth_rate: float
    diverged: bool
    measured_stable: bool
    verdict: str
    t_final: float


@dataclass(frozen=True)
class TuneResult:
    """A tune run (:func:`run_tune`).

    Attributes
    ----------
    name, config_yaml : str
    box : PerturbationBox
    mode : str
        ``diagonal`` (nu_x = nu_y = ν), ``fixed_nu_y`` or ``no_K_y``.
    nu_y : float or None
        The fixed ``nu_y`` of ``mode="fixed_nu_y"``.
    objective : str
    robust : RobustSet
        The robust stable set in ``s`` and its search record.
    robust_nu : ndarray, shape (k, 2)
        The robust stable set of ν (ascending; ``inf``: unbounded).
    boundaries : list of TuneBoundary
        Its finite ends ``> 0``, ascending in ν.
    candidates : list of CandidateResult
        One per candidate, ascending in ν.
    best : TuneChoice or None
        The recommendation (None when the robust set holds no candidate).
    pareto : list of int
        Indices into ``candidates`` of the Pareto front (max t_d, min tracking), ascending ν.
    requirement : TuneRequirement
    verification : TuneVerification or None
        None without ``tune.check`` or without a recommendation.
    verification_note : str
        Why there is no verification, else empty.
    delta_keys : tuple of str
        The perturbations reported in each worst ``δ``: those of ``tune.perturbations`` and
        any non-zero ``plant.perturbation``.
    """

    name: str
    config_yaml: str
    box: PerturbationBox
    mode: str
    nu_y: Optional[float]
    objective: str
    robust: RobustSet
    robust_nu: np.ndarray
    boundaries: list
    candidates: list = field(repr=False)
    best: Optional[TuneChoice] = None
    pareto: list = field(default_factory=list)
    requirement: Optional[TuneRequirement] = None
    verification: Optional[TuneVerification] = None
    verification_note: str = ""
    delta_keys: tuple = ("delta_A", "delta_B", "delta_C", "delta_D")

    @property
    def nu(self) -> np.ndarray:
        """The candidate ν [-]."""
        return np.array([c.nu for c in self.candidates])

    def array(self, attr: str) -> np.ndarray:
        """One float field of every candidate (``delay_margin``, ``tracking``, ...).

        Parameters
        ----------
        attr : str
            A numeric field of :class:`CandidateResult`.

        Returns
        -------
        ndarray, shape (n_candidates,)
        """
        return np.array([float(getattr(c, attr)) for c in self.candidates])

    def delta_array(self, attr: str) -> np.ndarray:
        """The ``δ`` of ``delay_delta``/``tracking_delta`` per candidate.

        Parameters
        ----------
        attr : {"delay_delta", "tracking_delta"}

        Returns
        -------
        ndarray, shape (n_candidates, 4)
            ``delta_A`` … ``delta_D`` (NaN where a candidate has none).
        """
        from ..core.robust import PERTURBATION_NAMES
        return np.array([[getattr(c, attr).get(n, np.nan) for n in PERTURBATION_NAMES]
                         for c in self.candidates], dtype=float).reshape(-1, 4)


def build_tune_task(cfg: Config):
    """Resolve a config with a ``tune`` section: the design, the box, the candidates.

    Parameters
    ----------
    cfg : Config

    Returns
    -------
    problem : RobustProblem
    nu : ndarray
        Candidate ν, ascending.
    mode : str
        ``diagonal``, ``fixed_nu_y`` or ``no_K_y``.

    Raises
    ------
    ConfigError
        ``tune`` when the section is missing; ``tune.nu_y`` with ``design.adapt_y: false``;
        anything :func:`~ocmsweep.sweeps.region.build_region_task` refuses.
    OcmSweepError
        When the design fails.

    Examples
    --------
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "t",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              "nu": [0.5, 1.0]}})
    >>> problem, nu, mode = build_tune_task(cfg)
    >>> problem.box.names, nu.tolist(), mode
    (('delta_A',), [0.5, 1.0], 'diagonal')
    """
    tn = cfg.tune
    if tn is None:
        raise ConfigError("the config has no 'tune' section (perturbation box, candidates)",
                          key="tune")
    if tn.nu_y is not None and not cfg.design.adapt_y:
        raise ConfigError("K_y is not adapted (design.adapt_y: false); remove nu_y",
                          key="tune.nu_y")
    mode = "no_K_y" if not cfg.design.adapt_y else ("fixed_nu_y" if tn.nu_y is not None
                                                    else "diagonal")
    region, _, _, _ = build_region_task(cfg)
    design = task_design(region)
    ranges = {k: (v if isinstance(v, (int, float)) else tuple(v))
              for k, v in tn.perturbations.items()}
    box = PerturbationBox.from_ranges(ranges, base=region.perturbation)
    d = cfg.delay
    problem = RobustProblem(design=design, plant_base=region.plant_base, box=box, at=d.at,
                            method=d.method, max_pencil_states=d.max_pencil_states)
    return problem, tune_nu_values(tn), mode


def task_design(region) -> "OcmDesign":
    """The OCM design of a resolved region task at the config's LTR ``rho`` (Eq. 31).

    Parameters
    ----------
    region : RegionTask
        From :func:`~ocmsweep.sweeps.region.build_region_task`.

    Returns
    -------
    OcmDesign
    """
    w = region.weights
    return design_ocm(region.model, Q_lqr=w.Q_lqr, R_lqr=w.R_lqr, Q_est=w.Q_est,
                      R_est=w.R_est, Q_lyap=w.Q_lyap, rho=w.rho, G_x=w.G_x, A_ref=w.A_ref)


def evaluate_candidate(task: TuneTask, item: tuple, tracking: bool = True) -> CandidateResult:
    """Worst-case delay margin and tracking over the box at one candidate ``(nu, s)``.

    Outside the robust stable set the delay margin is 0 (some ``δ`` of the box is unstable
    without delay: the first evaluated one is reported) and the tracking is ``inf``.  The
    worker function of :func:`run_tune` (pure: task and item in, result out).

    Parameters
    ----------
    task : TuneTask
    item : tuple of float
        ``(nu, s)``.
    tracking : bool
        Also search the worst tracking (``False``: only the delay margin, tracking NaN).

    Returns
    -------
    CandidateResult
    """
    nu, s = (float(x) for x in item)
    p = task.problem
    box = p.box
    nominal = tracking_h2(p.design, perturb(p.plant_base, **task.nominal), s)
    if not bool(in_intervals(s, task.robust_s)):
        return CandidateResult(nu=nu, s=s, robust_stable=False, delay_margin=0.0,
                               delay_delta=_unstable_delta(task, s), delay_source="unstable",
                               tracking=float("inf"), tracking_delta=_unstable_delta(task, s),
                               tracking_nominal=nominal, n_evaluations=0)
    td = worst_case(lambda u: p.delay_margin(u, s), box.k, grid=task.candidate_grid,
                    starts=task.candidate_starts, sense="min")
    if not tracking:
        return CandidateResult(nu=nu, s=s, robust_stable=True, delay_margin=td.value,
                               delay_delta=box.delta(td.u), delay_source=td.source,
                               tracking=float("nan"), tracking_delta={}, tracking_nominal=nominal,
                               n_evaluations=td.n_evaluations)
    tr = worst_case(lambda u: p.tracking(u, s), box.k, grid=task.candidate_grid,
                    starts=task.candidate_starts, sense="max")
    return CandidateResult(nu=nu, s=s, robust_stable=True, delay_margin=td.value,
                           delay_delta=box.delta(td.u), delay_source=td.source,
                           tracking=tr.value, tracking_delta=box.delta(tr.u),
                           tracking_nominal=nominal,
                           n_evaluations=td.n_evaluations + tr.n_evaluations)


def _unstable_delta(task, s):
    """A sampled ``δ`` at which ``s`` is unstable (the search's samples are in the task)."""
    p = task.problem
    for u in (p.box.vertices() if p.box.k else [np.zeros(0)]):
        if not bool(in_intervals(s, p.intervals(u))):
            return p.box.delta(u)
    best = worst_case(lambda u: float(bool(in_intervals(s, p.intervals(u)))), p.box.k,
                      grid=task.candidate_grid, starts=0, sense="min")
    return p.box.delta(best.u)


def run_tune(cfg: Config, *, jobs: int = JOBS, backend: Optional[Backend] = None,
             progress: Optional[Callable[[int, int], None]] = None,
             status: Optional[Callable[[str], None]] = None, base_dir=None) -> TuneResult:
    """Robust stable set, worst-case t_d and tracking over the box, the recommendation.

    See the module docstring for the steps; docs/tune.md for what is certified.

    Parameters
    ----------
    cfg : Config
        A validated config with a ``tune`` section.
    jobs : int
        Local worker processes for the candidates (when ``backend`` is not given).
    backend : Backend, optional
    progress : callable, optional
        ``progress(done, total)`` in candidates.
    status : callable, optional
        ``status(text)`` at each stage.
    base_dir : Path, optional
        Folder of the config (command files of ``tune.check``).

    Returns
    -------
    TuneResult

    Raises
    ------
    ConfigError
        As :func:`build_tune_task`; ``tune.check.*`` for a bad or too large check run.
    OcmSweepError
        When the design or an evaluation fails.

    Examples
    --------
    Eq. (29) with ``δ_A ∈ [0, 0.1]``, ``δ_C = -0.05`` (``δ_B = 0``):

    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "t",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              "nu": {"log": [0.01, 1.0], "num": 5}, "search": {"audit": 4}}})
    >>> r = run_tune(cfg, jobs=1)
    >>> r.robust_nu.round(6), r.boundaries[0].worst_delta["delta_A"]
    (array([[0.   , 1.334]]), 0.1)
    >>> round(r.best.nu, 4), round(r.best.delay_margin, 4), r.best.worst_delta["delta_A"]
    (1.0, 0.1694, 0.0)
    """
    tn = cfg.tune
    problem, nu, mode = build_tune_task(cfg)
    box = problem.box
    s_cand = nu_to_s(nu, mode=mode, nu_y=tn.nu_y)
    _tell(status, "robust stable set")
    sr = tn.search
    robust = robust_s_intervals(problem, grid=sr.grid, starts=sr.starts, audit=sr.audit,
                                seed=sr.seed)
    robust_nu = s_intervals_to_nu(robust.intervals, mode=mode, nu_y=tn.nu_y)
    boundaries = []
    for e in robust.ends:
        nu_e = float(s_to_nu(e.s, mode=mode, nu_y=tn.nu_y))
        if not (np.isfinite(nu_e) and nu_e > 0):
            continue
        conv = [float(s_to_nu(v, mode=mode, nu_y=tn.nu_y)) if np.isfinite(v) else float("nan")
                for v in (e.vertex_value, e.coarse_value, e.grid_value)]
        boundaries.append(TuneBoundary(nu=nu_e, s=e.s,
                                       side="upper" if e.side == "lower" else "lower",
                                       worst_delta=e.delta, source=e.source, nu_vertices=conv[0],
                                       nu_coarse_grid=conv[1], nu_grid=conv[2]))
    boundaries.sort(key=lambda b: b.nu)
    nominal = cfg.plant.perturbation.model_dump()
    task = TuneTask(problem=problem, robust_s=robust.intervals, candidate_grid=sr.candidate_grid,
                    candidate_starts=sr.candidate_starts, nominal=nominal)
    _tell(status, "worst cases at the candidates")
    backend = backend or Backend("loky", jobs=jobs)
    items = [(float(a), float(b)) for a, b in zip(nu, s_cand)]
    cands = run_chunks(evaluate_candidate, task, items, backend=backend, progress=progress)
    req = tn.require
    ok = [c.robust_stable and _meets(c.delay_margin, c.tracking, req) for c in cands]
    stable_idx = [i for i, c in enumerate(cands) if c.robust_stable]
    inside = [i for i in stable_idx
              if _inside(cands[i].nu, tn.boundary_factor, mode, tn, robust.intervals)]
    best = None
    if stable_idx:
        pool = ([i for i in inside if ok[i]] or [i for i in stable_idx if ok[i]] or inside
                or stable_idx)
        if tn.objective == "delay_margin":
            i = max(pool, key=lambda j: (cands[j].delay_margin, -cands[j].tracking))
        else:
            i = min(pool, key=lambda j: (cands[j].tracking, -cands[j].delay_margin))
        best = _choice(cands[i], refined=False)
        if tn.objective == "delay_margin" and np.isfinite(cands[i].delay_margin):
            _tell(status, "refining the best nu")
            best = _refine_best(task, cands, i, best, mode, tn, robust.intervals, req)
    if best is not None:
        best = _margins(problem, best, boundaries, sr)
    pareto = _pareto(cands, best)
    requirement = _requirement(req, cands, ok, best, stable_idx)
    verification, note = None, ""
    if best is None:
        note = "no candidate nu is robustly stable"
    elif tn.check is None:
        note = "no tune.check run configured"
    else:
        _tell(status, "simulating the recommendation")
        verification = _verify(cfg, problem, best, mode, tn, base_dir)
    return TuneResult(name=cfg.name, config_yaml=config_to_yaml(cfg), box=box, mode=mode,
                      nu_y=tn.nu_y, objective=tn.objective, robust=robust, robust_nu=robust_nu,
                      boundaries=boundaries, candidates=cands, best=best, pareto=pareto,
                      requirement=requirement, verification=verification,
                      verification_note=note,
                      delta_keys=tuple(n for n in ("delta_A", "delta_B", "delta_C", "delta_D")
                                       if n in tn.perturbations or nominal.get(n, 0.0) != 0.0))


def _inside(nu, f, mode, tn, robust_s) -> bool:
    """Whether ``ν/f`` and ``f ν`` are robustly stable too (``tune.boundary_factor``)."""
    s = nu_to_s(np.array([nu / f, nu, nu * f]), mode=mode, nu_y=tn.nu_y)
    iv = np.asarray(robust_s).reshape(-1, 2)
    return any(bool(np.all(in_intervals(s, row[None]))) for row in iv)


def _meets(td, tr, req) -> bool:
    return ((req.delay_margin is None or td >= req.delay_margin)
            and (req.tracking is None or tr <= req.tracking))


def _choice(c: CandidateResult, refined: bool) -> TuneChoice:
    return TuneChoice(nu=c.nu, s=c.s, delay_margin=c.delay_margin, worst_delta=c.delay_delta,
                      tracking=c.tracking, tracking_delta=c.tracking_delta, refined=refined)


def _refine_best(task, cands, i, best, mode, tn, robust_s, req):
    """Maximise the worst-case t_d between the neighbours of the best candidate (log ν)."""
    lo = cands[i - 1].nu if i > 0 else cands[i].nu
    hi = cands[i + 1].nu if i + 1 < len(cands) else cands[i].nu
    if not lo < hi:
        return best
    p = task.problem
    seen = {}

    def worst(lognu):
        nu = float(np.exp(lognu))
        s = float(nu_to_s(nu, mode=mode, nu_y=tn.nu_y))
        if not (bool(in_intervals(s, robust_s))
                and _inside(nu, tn.boundary_factor, mode, tn, robust_s)):
            return 0.0
        c = evaluate_candidate(task, (nu, s), tracking=False)
        seen[lognu] = c
        return -c.delay_margin

    minimize_scalar(worst, bounds=(np.log(lo), np.log(hi)), method="bounded",
                    options={"xatol": 1e-3, "maxiter": 16})
    need = _meets(best.delay_margin, best.tracking, req)     # keep a met requirement met
    if not seen:
        return best
    top = max(seen.values(), key=lambda c: c.delay_margin).nu
    # The optimum is known to ~1e-3 (xatol in log nu): report it to 4 significant digits, so
    # that another CPU's rounding (a different optimiser path) gives the same nu.
    e = np.floor(np.log10(top)) - 3
    for nu in sorted({np.floor(top / 10 ** e) * 10 ** e, np.ceil(top / 10 ** e) * 10 ** e},
                     key=lambda v: abs(v - top)):
        nu = float(f"{nu:.4g}")
        s = float(nu_to_s(nu, mode=mode, nu_y=tn.nu_y))
        if not (lo <= nu <= hi and bool(in_intervals(s, robust_s))
                and _inside(nu, tn.boundary_factor, mode, tn, robust_s)):
            continue
        full = evaluate_candidate(task, (nu, s))             # with the worst tracking
        if full.delay_margin > best.delay_margin and (
                not need or _meets(full.delay_margin, full.tracking, req)):
            return _choice(full, refined=True)
    return best


def _margins(problem, best, boundaries, sr) -> TuneChoice:
    """The worst spectral abscissa over the box and the distance to the nearest boundary."""
    import dataclasses
    wa = worst_case(lambda u: problem.abscissa(u, best.s), problem.box.k,
                    grid=sr.candidate_grid, starts=sr.candidate_starts, sense="max")
    ratios = [min(best.nu / b.nu, b.nu / best.nu) for b in boundaries]
    return dataclasses.replace(best, worst_abscissa=wa.value,
                               abscissa_delta=problem.box.delta(wa.u),
                               boundary_ratio=max(ratios) if ratios else float("inf"))


def _pareto(cands, best) -> list:
    """Indices of the candidates no other robust candidate beats in both t_d and tracking."""
    pts = [(i, c.delay_margin, c.tracking) for i, c in enumerate(cands)
           if c.robust_stable and np.isfinite(c.tracking)]
    front = []
    for i, td, tr in pts:
        dominated = any((td2 >= td and tr2 <= tr) and (td2 > td or tr2 < tr)
                        for _, td2, tr2 in pts)
        if best is not None and best.delay_margin >= td and best.tracking <= tr and \
                (best.delay_margin > td or best.tracking < tr):
            dominated = True
        if not dominated:
            front.append(i)
    return front


def _requirement(req, cands, ok, best, stable_idx) -> TuneRequirement:
    n_ok = int(sum(ok))
    parts = []
    if req.delay_margin is not None:
        parts.append(f"worst-case t_d >= {req.delay_margin:g} s")
    if req.tracking is not None:
        parts.append(f"worst-case tracking <= {req.tracking:g}")
    want = " and ".join(parts)
    if not stable_idx:
        msg = ("no candidate nu is stable for every plant of the box; widen the nu "
               "candidates or shrink the box")
        return TuneRequirement(req.delay_margin, req.tracking, False, 0, msg)
    if not parts:
        return TuneRequirement(None, None, True, n_ok, "no requirement given")
    met = best is not None and _meets(best.delay_margin, best.tracking, req)
    if met:
        msg = f"{n_ok} of {len(cands)} candidates meet {want}; the recommendation does"
        return TuneRequirement(req.delay_margin, req.tracking, True, n_ok, msg)
    tds = [cands[i].delay_margin for i in stable_idx]
    trs = [cands[i].tracking for i in stable_idx]
    bits = []
    if req.delay_margin is not None:
        j = stable_idx[int(np.argmax(tds))]
        if best is not None:
            bits.append(f"the recommendation nu = {best.nu:.4g} (kept the boundary factor "
                        f"inside the robust set) has a worst-case t_d of "
                        f"{best.delay_margin:.4g} s")
        bits.append(f"the largest worst-case t_d over the robust set is {max(tds):.4g} s "
                    f"(at nu = {cands[j].nu:.4g}), below the required {req.delay_margin:g} s")
    if req.tracking is not None:
        bits.append(f"the smallest worst-case tracking is {min(trs):.4g} "
                    f"(required <= {req.tracking:g})")
    msg = (f"no candidate nu meets {want}: " + "; ".join(bits)
           + "; the recommendation is the best for the objective, not a qualified choice")
    return TuneRequirement(req.delay_margin, req.tracking, False, 0, msg)


def _verify(cfg, problem, best, mode, tn, base_dir) -> TuneVerification:
    from .simulation import resolve_run, run_cases
    merged = merge_runs(cfg.simulation.defaults if cfg.simulation else None, tn.check)
    if mode == "diagonal":
        merged["nu"] = best.nu
    elif mode == "fixed_nu_y":
        merged["nu_x"], merged["nu_y"] = best.nu, tn.nu_y
    else:
        merged["nu_x"] = best.nu
    merged.pop("perturbation", None)
    merged["perturbation"] = Perturbation(**best.worst_delta)
    run = resolve_run(cfg, merged, name="tune_check", key="tune.check", base_dir=base_dir)
    check_run(run, cfg.resources, check=True)      # run_cases checks at half the step
    res = run_cases([run])[0]
    u = _unit_of(problem.box, best.worst_delta)
    alpha = problem.abscissa(u, best.s)
    tau = float(run.kwargs["delay"])
    predicted = bool(alpha < 0 and tau < best.delay_margin)
    growth = float(res.growth_rate[0])
    diverged = bool(res.diverged[0])
    measured = bool(not diverged and np.isfinite(growth) and growth <= 0.0)
    return TuneVerification(nu=best.nu, worst_delta=best.worst_delta, tau=tau,
                            predicted_abscissa=alpha, predicted_stable=predicted,
                            growth_rate=growth, diverged=diverged, measured_stable=measured,
                            verdict="agrees" if predicted == measured else "disagrees",
                            t_final=float(run.kwargs["t_final"]))


def _unit_of(box: PerturbationBox, delta: dict) -> np.ndarray:
    if box.k == 0:
        return np.zeros(0)
    v = np.array([delta[n] for n in box.names])
    return (v - box.lower) / (box.upper - box.lower)


def _tell(status, text):
    if status is not None:
        status(text)
