"""``ocm.tune``: choose ν with worst-case guarantees over a box of plant perturbations.

Builds the config a YAML ``tune:`` section would give and runs
:func:`ocmsweep.sweeps.tune.run_tune`, the computation ``ocmsweep tune`` runs, so the numbers
are the CLI's.  Nothing is written unless you call ``.save(path)``.  The result is a
:class:`TuneStudy`, a :class:`~ocmsweep.api.results.Study` like the others (``to_xarray``,
``plot``, ``save``, ``summary``, ``to_mat``; ``ocm.open`` reads its file back).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..defaults import API_JOBS
from ..config.spec import Config
from ..config.tune import check_tune_size
from ..sweeps.engine import Backend
from ..sweeps.tune import TuneResult, run_tune
from .configure import coerce_config, design_section, suggest_keywords
from .results import Study

__all__ = ["tune", "TuneStudy"]


@dataclass(frozen=True, repr=False)
class TuneStudy(Study):
    """Robust choice of ν over a perturbation box (see :func:`tune`).

    Attributes
    ----------
    config : Config or None
        The validated config that was run (``None`` for a study read by ``ocm.open`` whose
        stored config no longer validates).
    result : TuneResult
        The full result (candidates, robust set and its search record, recommendation).

    Examples
    --------
    >>> import ocmsweep as ocm
    >>> t = ocm.tune(([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]]),
    ...              perturbations={"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              nu=[0.1, 1.0], search={"audit": 4})
    >>> [(lo, round(hi, 10)) for lo, hi in t.robust_nu_stable]   # exact end, 10 digits
    [(0.0, 1.3339998038)]
    """

    config: Config
    result: TuneResult

    @property
    def robust_nu_stable(self) -> list:
        """Intervals ``(lo, hi)`` of ν stable for every evaluated ``δ`` (``inf``: unbounded)."""
        return [(float(a), float(b)) for a, b in self.result.robust_nu]

    @property
    def best(self):
        """The recommendation (:class:`~ocmsweep.sweeps.tune.TuneChoice`) or None."""
        return self.result.best

    @property
    def nu(self) -> np.ndarray:
        """The candidate ν [-]."""
        return self.result.nu

    @property
    def delay_margin(self) -> np.ndarray:
        """Worst-case delay margin t_d [s] per candidate (0 outside the robust set)."""
        return self.result.array("delay_margin")

    @property
    def tracking(self) -> np.ndarray:
        """Worst-case relative H2 tracking error per candidate (inf outside the robust set)."""
        return self.result.array("tracking")

    def data(self):
        """The declared variables (:func:`ocmsweep.io.declarations_tune.tune_data`).

        Over ``nu`` (the candidates) ``robust_stable``, ``worst_delay_margin`` [s] with
        ``worst_delay_margin_status``, ``worst_tracking``, ``tracking_nominal``, ``pareto``,
        the worst ``δ`` over (``nu``, ``perturbation``); the box; the robust set
        (``robust_nu_stable`` over ``interval``, ``bound``) and its ends (``boundary_*``);
        the recommendation ``best_*`` and the check ``verification_*`` as scalars with the
        flags ``has_best``, ``has_verification``.

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> t = ocm.tune(([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]]),
        ...              perturbations={"delta_A": [0.0, 0.1], "delta_C": -0.05},
        ...              nu=[0.1, 2.0], search={"audit": 4})
        >>> ds = t.to_xarray()                   # robustly stable below nu = 1.334
        >>> ds["worst_delay_margin"].dims, ds["robust_stable"].values.tolist()
        (('nu',), [True, False])
        >>> str(ds["worst_delay_margin_status"].attrs["flag_meanings"])
        'finite not_robustly_stable delay_independent'
        """
        from ..io.declarations_tune import tune_data
        return tune_data(self.result)

    def summary(self) -> dict:
        """The ``--json`` summary of ``ocmsweep tune`` (docs/json/tune.schema.json).

        Returns
        -------
        dict

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> t = ocm.tune(([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]]),
        ...              perturbations={"delta_A": [0.0, 0.1]}, nu=[0.1], search={"audit": 4})
        >>> sorted(t.summary())[:4]
        ['best', 'boundaries', 'certification', 'mode']
        """
        from ..workflows.tune import tune_summary
        return tune_summary(self.result)

    def plot(self):
        """Worst-case t_d and tracking against ν, and the Pareto front; nothing is written.

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> import ocmsweep as ocm
        >>> t = ocm.tune(([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]]),
        ...              perturbations={"delta_A": [0.0, 0.1]}, nu=[0.1, 1.0],
        ...              search={"audit": 4})
        >>> type(t.plot()).__name__
        'Figure'
        """
        from ..plots.tune import tune_figure
        return tune_figure(self.result)

    def save(self, path) -> Path:
        """Write the HDF5 file ``ocmsweep tune`` writes (atomically).

        Parameters
        ----------
        path : str or Path
            Target file (its folder must exist).

        Returns
        -------
        Path

        Examples
        --------
        >>> import ocmsweep as ocm, tempfile, pathlib
        >>> t = ocm.tune(([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]]),
        ...              perturbations={"delta_A": [0.0, 0.1]}, nu=[0.1], search={"audit": 4})
        >>> t.save(pathlib.Path(tempfile.mkdtemp()) / "t.h5").suffix
        '.h5'
        """
        from ..io.tune import write_tune
        return write_tune(self.result, path, summary=self.summary())

    def _headline(self):
        from ..io.tables import fmt_interval, table_text
        from ..workflows.tune import tune_tables
        r, s = self.result, self.summary()
        n = len(r.candidates)
        axes = ", ".join(r.box.names) or "none free"
        robust = " ∪ ".join(fmt_interval(iv) for iv in s["robust_nu_stable"]) or "empty"
        b = s["best"]
        best = ("no recommendation" if b is None else
                f"recommended ν = {b['nu']:.6g}: worst t_d "
                f"{'∞' if b['delay_margin'] is None else format(b['delay_margin'], '.4g')} s, "
                f"worst tracking "
                f"{'∞' if b['tracking'] is None else format(b['tracking'], '.4g')}")
        title = (f"TuneStudy {r.name!r}: ν robust over a box of {r.box.k} perturbation "
                 f"axes ({axes}), {n} candidate{'s' * (n != 1)}\n"
                 f"  robust stable ν ∈ {robust}; {best}")
        tables, _ = tune_tables(r, limit=8)
        headers, rows = table_text(tables[1])
        return title, headers, rows


@suggest_keywords
def tune(model, *, perturbations: Optional[dict] = None, nu=None, nu_y=None,
         objective: Optional[str] = None, require: Optional[dict] = None,
         search: Optional[dict] = None, check: Optional[dict] = None,
         boundary_factor: Optional[float] = None, plant=None,
         perturbation: Optional[dict] = None, lqr: Optional[dict] = None,
         kalman: Optional[dict] = None, lyapunov_Q=None, reference_A=None,
         adapt_y: Optional[bool] = None, adapt_mask=None, delay: Optional[dict] = None,
         name: str = "tune", jobs: int = API_JOBS,
         progress: Optional[Callable[[int, int], None]] = None) -> TuneStudy:
    """Choose ν with worst-case guarantees over a box of perturbations (docs/tune.md).

    Parameters
    ----------
    model : control.StateSpace, LinearModel, tuple, BuiltinModel, Config or str
        The controller's model, or a whole config with a ``tune`` section (then no other
        model/design/tune keyword may be given).
    perturbations : dict
        The box: ``delta_A`` … ``delta_D`` as ``[lo, hi]`` or a fixed number (``tune.perturbations``).
    nu : array_like or dict, optional
        Candidates (> 0), a list or ``{"log": [lo, hi], "num": N}``; default
        ``{log: [1e-3, 1e3], num: 201}``.
    nu_y : float, optional
        A fixed ``nu_y`` (candidates along ``nu_x``); default ``nu_y = nu_x``.
    objective : {"delay_margin", "tracking"}, optional
        Maximise the worst-case t_d (default) or minimise the worst-case tracking error.
    require : dict, optional
        ``{"delay_margin": t_min [s], "tracking": e_max}``.
    search : dict, optional
        ``grid``, ``starts``, ``audit``, ``candidate_grid``, ``candidate_starts``, ``seed``.
    check : dict, optional
        A simulation run (``gamma_x``, ``gamma_y``, ``x0``, ``t_final``, ``tau``, …) made at the
        recommended ν on the worst-case plant.
    boundary_factor : float, optional
        Keep the recommendation this factor inside the robust set (default 1.25).
    plant : model forms, optional
        The true plant's base (default: the model).
    perturbation : dict, optional
        ``plant.perturbation``: values of the ``delta_*`` not in the box, and the nominal
        plant of ``tracking_nominal``.
    lqr, kalman, lyapunov_Q, reference_A, adapt_y, adapt_mask
        The design, as :func:`ocmsweep.region`.
    delay : dict, optional
        The ``delay`` section (``at``, ``method``, ``max_pencil_states``).
    name : str
        Name of the study.
    jobs : int
        Worker processes for the candidates (1: this process).
    progress : callable, optional
        ``progress(done, total)`` in candidates.

    Returns
    -------
    TuneStudy

    Raises
    ------
    ConfigError
        For bad input, with the YAML key path (``tune.perturbations: ...``).
    TypeError
        When a config is combined with model/design/tune keywords.

    Examples
    --------
    Eq. (29) with ``δ_A ∈ [0, 0.1]``, ``δ_C = -0.05``: stable for every plant of the box
    below ν = 1.334 (set by ``δ_A = 0.1``):

    >>> import ocmsweep as ocm
    >>> t = ocm.tune(([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]]),
    ...              perturbations={"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              nu=[0.1, 0.5, 1.0], search={"audit": 4})
    >>> t.result.boundaries[0].worst_delta["delta_A"], t.best.nu     # best of the candidates
    (0.1, 1.0)
    """
    design = design_section(lqr=lqr, kalman=kalman, lyapunov_Q=lyapunov_Q,
                            reference_A=reference_A, adapt_y=adapt_y, adapt_mask=adapt_mask)
    section = {k: v for k, v in (("perturbations", perturbations), ("nu", nu), ("nu_y", nu_y),
                                 ("objective", objective), ("require", require),
                                 ("search", search), ("check", check),
                                 ("boundary_factor", boundary_factor)) if v is not None}
    given = {"plant": plant, "perturbation": perturbation, "delay": delay, **section,
             **design}
    cfg = coerce_config(model, name=name, given=given, plant=plant, perturbation=perturbation,
                        design=design, tune=section, delay=delay)
    check_tune_size(cfg.tune, cfg.resources)
    base = Path(model).resolve().parent if isinstance(model, (str, Path)) else None
    return TuneStudy(config=cfg, result=run_tune(cfg, backend=Backend("loky", jobs=jobs),
                                                 progress=progress, base_dir=base))
