"""``ocmsweep flutter-suppression``: the Sections IV.B-V workflow on the built-in ``gtm_like``."""

from __future__ import annotations

import dataclasses
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..defaults import JOBS, OUT_DIR
from ..config.spec import Config, RangeAxis, config_to_yaml, load_config
from ..config.limits import check_config_size
from ..sweeps.lock import result_lock
from ..errors import ConfigError
from ..io.hdf5 import atomic_path, check_targets, ensure_out_dir
from ..io.suppression import (RUN_COLUMNS, SUPPRESSION_LABELS, suppression_data,
                              suppression_summary, write_suppression)
from ..io.tables import Column, TableData, convergence_text, fmt_interval, num_text
from ..suppression.result import SuppressionAnalysis, SuppressionResult, SuppressionRuns

__all__ = ["SuppressionRun", "flutter_suppression", "suppression_tables",
           "suppression_run_tables"]


@dataclass(frozen=True)
class SuppressionRun:
    """The result, its JSON summaries and the written files.

    Attributes
    ----------
    result : SuppressionResult
        What was computed (the analysis and, with ``simulate``, the runs); its variables
        are declared in :mod:`ocmsweep.io.suppression`.
    summary : dict
        The analysis summary (exact stable ``nu_x`` set, poles): ``--json`` without
        ``--simulate``.
    h5_path : Path or None
        ``<name>_suppression.h5`` (the analysis).
    runs : dict or None
        With ``simulate``: the JSON of the runs (``open_loop``, ``cases``; plus
        ``readings``, ``transient_map`` when set): ``--simulate --json``.
    runs_h5_path : Path or None
        ``<name>_suppression_runs.h5`` (the analysis and the runs).
    figures : tuple of Path
        PNGs of Figs. 12-14, the accelerometer comparison and the transient map.
    """

    result: SuppressionResult
    summary: dict
    h5_path: Path | None
    runs: dict | None = None
    runs_h5_path: Path | None = None
    figures: tuple = ()

    @property
    def cases(self) -> tuple:
        """:class:`ocmsweep.suppression.runs.CaseResult` of the three runs (empty without
        ``simulate``)."""
        return () if self.result.runs is None else self.result.runs.cases


def flutter_suppression(*, config, out_dir=OUT_DIR, write: bool = True,
                        simulate: bool = False, jobs: int = JOBS,
                        check: bool = True) -> SuppressionRun:
    """Tracking + flutter LQG, OCM reference model and the exact stable ``nu_x`` set.

    The controller model is ``model`` (``builtin: gtm_like`` parameters), the true plant is
    ``plant`` (``builtin: gtm_like`` at its trim, with ``plant.perturbation`` δA, δB), the
    reference model is designed at ``suppression.reference_mach`` (Section V.B).  Reports the
    elastic poles without and with the nominal flutter controller, whether the reference model
    is Hurwitz, the exact stable ``nu_x`` intervals (Eq. 50 with G_x on x_int and the elastic
    positions) and, on the ``suppression.nu_x`` axis, the spectral abscissa of A_cl∞.

    With ``simulate``: the three runs of Figs. 12-14 (``suppression.runs``,
    :mod:`ocmsweep.suppression.runs`), written to ``<name>_suppression_runs.h5`` (with the
    analysis: the whole study) and ``<name>_fig12_tracking_only.png`` …
    ``<name>_fig14_adaptive.png``.

    Parameters
    ----------
    config : str, Path or Config
        YAML path or a validated config with ``model.builtin`` and ``plant.builtin``
        ``gtm_like`` and a ``suppression`` section (``reference_mach``, ``weights``: fields of
        :class:`ocmsweep.suppression.servo.FlutterWeights`, ``nu_x`` axis, ``runs``).
    out_dir : str or Path
        Output directory (created if missing, only with ``write``).
    write : bool
        Write ``<name>_suppression.h5`` (and, with ``simulate``, the runs' HDF5 file and
        PNGs); without it nothing is written.
    simulate : bool
        Also run the three time-domain cases of Figs. 12-14 (``--simulate``) and, when
        set, ``suppression.runs.readings`` and ``suppression.runs.map``; each run at the
        step of :func:`ocmsweep.suppression.runs.case_step` unless ``suppression.runs.dt``
        is given.
    jobs : int
        Worker processes for the runs (``--jobs``).
    check : bool
        Repeat every run at half its step and report the change of its metrics
        (``convergence`` per case; ``--no-check`` skips it).

    Returns
    -------
    SuppressionRun
        ``result`` (:class:`~ocmsweep.suppression.result.SuppressionResult`, declared in
        :mod:`ocmsweep.io.suppression`; ``ocm.flutter_suppression`` wraps it in a
        ``SuppressionStudy``); ``summary`` (made from that declaration): ``nu_x`` and
        ``spectral_abscissa`` [1/s] of A_cl∞ on the ``nu_x`` axis, the three least-damped
        ``elastic_poles_tracking_only`` and ``elastic_poles_nominal_flutter_control``
        [1/s, rad/s], ``nominal_abscissa`` and ``reference_abscissa`` [1/s], ``nu_x_stable``
        (exact stable intervals, ``None`` upper bound = +inf) and ``nu_x_boundaries``;
        ``h5_path``; with ``simulate`` also ``runs``, ``runs_h5_path``, ``figures`` and
        ``cases``.  ``<name>_suppression.h5`` holds the analysis,
        ``<name>_suppression_runs.h5`` the analysis and the runs (both open with
        :func:`ocmsweep.open`).

    Raises
    ------
    ConfigError
        ``suppression`` (section missing), ``model.builtin`` (not ``gtm_like`` for model and
        plant), ``suppression.weights`` (unknown weight), ``<model|plant>.parameters.calibration``
        (unknown calibration), ``plant.perturbation`` (``delta_C``/``delta_D`` given), or
        an existing output that may not be replaced; nothing is written then.

    Examples
    --------
    ``configs/gtm_suppression.yaml`` (paper calibration, plant at Mach 0.80 above the
    flutter boundary); about 10-30 s, so not run as a doctest:

    >>> run = flutter_suppression(config="configs/gtm_suppression.yaml", write=False)
    ...                                                                 # doctest: +SKIP
    >>> run.summary["nu_x_stable"], round(run.summary["reference_abscissa"], 4)
    ...                                                                 # doctest: +SKIP
    ([[5.733686298861531, None]], -0.3188)
    >>> run.summary["elastic_poles_tracking_only"][0]   # the unstable flutter pair
    ...                                                                 # doctest: +SKIP
    {'re': 0.18496485925269646, 'im': 39.89954417556782}
    """
    from ..suppression import servo as S

    cfg = config if isinstance(config, Config) else load_config(config)
    check_config_size(cfg, "flutter-suppression")  # sizes bounded before any allocation
    sp = cfg.suppression
    if sp is None:
        raise ConfigError("missing suppression section", key="suppression")
    if cfg.model.builtin != "gtm_like" or cfg.plant.builtin != "gtm_like":
        raise ConfigError("needs model.builtin and plant.builtin: gtm_like", key="model.builtin")
    known = {f.name for f in dataclasses.fields(S.FlutterWeights)}
    bad = set(sp.weights) - known
    if bad:
        raise ConfigError(f"unknown weight(s) {sorted(bad)}; known: {sorted(known)}",
                          key="suppression.weights")
    w = S.FlutterWeights(**sp.weights)
    rs = sp.runs
    if simulate and rs.dt is not None:         # a given step: its runs bounded before the design
        from ..sweeps.budget import check_fixed_steps
        n_map = len(rs.map.gamma_scale) * len(rs.map.nu_x) if rs.map is not None else 0
        check_fixed_steps(t_final=rs.t_final, dt=rs.dt / 2 if check else rs.dt,
                          n_runs=(3 + len(rs.readings) + n_map) * (2 if check else 1),
                          limits=cfg.resources, key="suppression.runs", n_state=255, n_gain=320,
                          n_inputs=5, record_every=max(1, int(round(0.01 / rs.dt))))
    if write:
        check_targets([Path(out_dir) / f"{cfg.name}_suppression.h5"]
                      + ([Path(out_dir) / f"{cfg.name}_suppression_runs.h5"] if simulate else []))
    mp, pp = dict(cfg.model.parameters), dict(cfg.plant.parameters)
    common = {k: mp.get(k, d) for k, d in (("altitude_ft", 25000.0), ("fuel_fraction", 0.8),
                                           ("n_modes", 10), ("calibration", None))}
    from ..models.ase.aircraft import CALIBRATIONS
    for sec, params in (("model", mp), ("plant", pp)):
        cal = params.get("calibration")
        if cal is not None and cal not in CALIBRATIONS:
            raise ConfigError(f"unknown calibration {cal!r}; known: {sorted(CALIBRATIONS)}",
                              key=f"{sec}.parameters.calibration")
    pert = cfg.plant.perturbation
    if pert.delta_C or pert.delta_D:
        raise ConfigError("only delta_A and delta_B are supported here", key="plant.perturbation")
    ctl = S.ase_plant(mp.get("mach", 0.78), **common)
    plant = S.ase_plant(pp.get("mach", 0.80), pp.get("altitude_ft", common["altitude_ft"]),
                        pp.get("fuel_fraction", common["fuel_fraction"]),
                        delta_A=pert.delta_A, delta_B=pert.delta_B,
                        n_modes=pp.get("n_modes", common["n_modes"]),
                        calibration=pp.get("calibration", common["calibration"]))
    refp = S.ase_plant(sp.reference_mach, **common)
    design = S.design_flutter_suppression(ctl, w)
    ref = S.reference_model_at(S.design_flutter_suppression(refp, w))
    nu = sp.nu_x.values() if isinstance(sp.nu_x, RangeAxis) else np.asarray(sp.nu_x, float)
    if not simulate:
        analysis, runs = _analysis(design, ref, plant, nu), None
    else:
        # the linear analysis in a thread beside the runs' worker processes (LAPACK
        # releases the GIL; it would otherwise hold up the runs by its few seconds)
        with ThreadPoolExecutor(max_workers=1) as pool:
            pending = pool.submit(_analysis, design, ref, plant, nu)
            runs = _simulate(cfg, design, ref, plant, pp, common, jobs, check)
            analysis = pending.result()
    result = SuppressionResult(name=cfg.name, config_yaml=config_to_yaml(cfg),
                               analysis=analysis, runs=runs)
    full = suppression_summary(suppression_data(result))
    summary = {k: v for k, v in full.items() if k != "runs"}
    h5 = runs_h5 = None
    figs = ()
    if write:
        od = ensure_out_dir(out_dir)
        target = od / f"{cfg.name}_suppression.h5"
        with result_lock(target):                               # one writer per result
            h5 = write_suppression(dataclasses.replace(result, runs=None), target,
                                   summary=summary)
        if simulate:
            target = od / f"{cfg.name}_suppression_runs.h5"
            with result_lock(target):
                runs_h5 = write_suppression(result, target, summary=full)
            figs = _write_figures(result, od)
    return SuppressionRun(result=result, summary=summary, h5_path=h5, runs=full.get("runs"),
                          runs_h5_path=runs_h5, figures=figs)


def _analysis(design, ref, plant, nu) -> SuppressionAnalysis:
    """The linear loop: elastic poles, the exact stable ν_x set, the abscissa on ``nu``."""
    from ..suppression import servo as S
    no_flutter = S.closed_loop(design, ref, plant, flutter_control=False)
    loop = S.closed_loop(design, ref, plant)
    stable = S.stable_nu_x(loop)
    alpha = np.array([np.linalg.eigvals(loop.matrix(v)).real.max() for v in nu])
    return SuppressionAnalysis(
        nu_x=np.asarray(nu, dtype=float), spectral_abscissa=alpha,
        elastic_poles_tracking_only=S.elastic_poles(no_flutter.matrix(np.inf), plant)[:3],
        elastic_poles_nominal_flutter_control=S.elastic_poles(loop.matrix(np.inf), plant)[:3],
        nominal_abscissa=float(np.linalg.eigvals(loop.matrix(np.inf)).real.max()),
        reference_abscissa=float(np.linalg.eigvals(ref.A_ref).real.max()),
        nu_x_stable=np.asarray(stable.nu_intervals, dtype=float).reshape(-1, 2),
        nu_x_boundaries=np.asarray(stable.nu_boundaries, dtype=float).ravel())


def _simulate(cfg, design, ref, plant, pp, common, jobs, check) -> SuppressionRuns:
    from ..suppression import runs as R
    from ..suppression import servo as S
    from ..models.ase.aircraft import flutter_mach
    from ..sweeps.engine import Backend
    from ..sweeps.suppression import run_suppression_cases

    rs = cfg.suppression.runs
    settings = R.RunSettings(check=check, **{k: getattr(rs, k) for k in (
        "t_final", "dt", "amplitude_deg", "width", "t_start", "nu_x", "gamma_x_int",
        "gamma_x_elastic", "gamma_scale", "normalise", "limits", "window", "observer_input")})
    out = run_suppression_cases(
        design, ref, plant, settings, readings=tuple(rs.readings),
        map_gamma_scale=rs.map.gamma_scale if rs.map is not None else (),
        map_nu_x=rs.map.nu_x if rs.map is not None else (),
        backend=Backend("loky", jobs=jobs), max_steps=cfg.resources.max_simulation_steps)
    fm = flutter_mach(pp.get("altitude_ft", common["altitude_ft"]),
                      pp.get("fuel_fraction", common["fuel_fraction"]),
                      n_modes=pp.get("n_modes", common["n_modes"]),
                      calibration=pp.get("calibration", common["calibration"]))
    ol = S.elastic_poles(plant.model.A, plant)
    return SuppressionRuns(flutter_mach=None if fm.mach is None else float(fm.mach),
                           unstable_pair=complex(ol[0]), cases=out.cases,
                           window=float(settings.window), readings=out.readings,
                           transient_map=out.transient_map)


def _write_figures(result: SuppressionResult, od: Path) -> tuple:
    """The PNGs of Figs. 12-14, the accelerometer comparison and the transient map."""
    from ..plots.suppression import suppression_figures

    paths = []
    for stem, fig in suppression_figures(result).items():
        p = od / f"{result.name}_{stem}.png"
        with atomic_path(p) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
        paths.append(p)
    return tuple(paths)


def suppression_tables(s: dict):
    """Key numbers as a two-column table; the ν_x axis as a second table.

    First table (quantity, value): the three least-damped elastic poles with the tracking
    LQG only and with the nominal flutter control, the spectral abscissae [1/s] of the
    nominal flutter loop and of the reference model, and the exact stable ν_x set
    (Eq. 50).  Second table: the spectral abscissa [1/s] of A_cl∞ at each ν_x of
    ``suppression.nu_x`` and whether it is negative.

    Parameters
    ----------
    s : dict
        The summary of :func:`ocmsweep.workflows.suppression.flutter_suppression`:
        ``name``, ``elastic_poles_tracking_only`` and
        ``elastic_poles_nominal_flutter_control`` (lists of ``{"re", "im"}`` [1/s],
        [rad/s]), ``nominal_abscissa``, ``reference_abscissa`` [1/s], ``nu_x_stable``
        (``[lo, hi]`` intervals, ``hi`` ``None``: ∞), ``nu_x`` and
        ``spectral_abscissa`` [1/s].

    Returns
    -------
    tables : list of TableData
        ``"NAME: flutter suppression"`` and ``"NAME: spectral abscissa of A_cl∞ on the
        ν_x axis"``.
    notes : list of str
        Always empty.

    Examples
    --------
    A hand-made summary with numbers of ``configs/gtm_suppression.yaml`` (rounded; one
    pole each, three points of the ν_x axis):

    >>> s = {"name": "gtm_suppression",
    ...      "elastic_poles_tracking_only": [{"re": 0.18496, "im": 39.8995}],
    ...      "elastic_poles_nominal_flutter_control": [{"re": -2.19956, "im": 160.519}],
    ...      "nominal_abscissa": -0.260576, "reference_abscissa": -0.318837,
    ...      "nu_x_stable": [[5.733686, None]],
    ...      "nu_x": [5.011872, 6.309573, 7.943282],
    ...      "spectral_abscissa": [0.990445, -0.283862, -0.277666]}
    >>> (t1, t2), notes = suppression_tables(s)
    >>> for quantity, value in t1.rows:
    ...     print(f"{quantity}: {value}")
    elastic poles, tracking LQG only: 0.185 ± 39.9j
    elastic poles, with nominal flutter control: -2.2 ± 160.5j
    spectral abscissa, nominal flutter control [1/s]: -0.2606
    reference model spectral abscissa [1/s]: -0.3188
    stable ν_x (exact, Eq. 50): (5.73369, ∞)
    >>> [[c.fmt(v) for c, v in zip(t2.columns, row)] for row in t2.rows]
    [['5.01187', '0.990445', 'no'], ['6.30957', '-0.283862', 'yes'], ['7.94328', '-0.277666', 'yes']]
    """
    poles = lambda ps: ", ".join(f"{p['re']:.4g} ± {abs(p['im']):.4g}j" for p in ps) or "none"  # noqa: E731
    ivs = " ∪ ".join(fmt_interval(iv) for iv in s["nu_x_stable"]) or "none"
    kv = [("elastic poles, tracking LQG only", poles(s["elastic_poles_tracking_only"])),
          ("elastic poles, with nominal flutter control",
           poles(s["elastic_poles_nominal_flutter_control"])),
          ("spectral abscissa, nominal flutter control [1/s]", num_text(s["nominal_abscissa"], ".4g")),
          ("reference model spectral abscissa [1/s]", num_text(s["reference_abscissa"], ".4g")),
          ("stable ν_x (exact, Eq. 50)", ivs)]
    t1 = TableData(f"{s['name']}: flutter suppression", [Column("quantity", "quantity", str),
                                                           Column("value", "value", str)],
                   [list(r) for r in kv])
    t2 = TableData(f"{s['name']}: spectral abscissa of A_cl∞ on the ν_x axis",
                   [Column("ν_x", "nu_x"), Column("spectral abscissa [1/s]", "spectral_abscissa"),
                    Column("stable", "stable", lambda v: "yes" if v else "no")],
                   [[n, a, a < 0] for n, a in zip(s["nu_x"], s["spectral_abscissa"])])
    return [t1, t2], []


def suppression_run_tables(r: dict):
    """The three runs of Figs. 12-14 as one table (and the transient map, if any).

    One row per run: whether it diverged, the accelerometer RMS over the last 15 s
    [m/s²], the largest flap command [deg], the fraction of samples at a limit, the
    least-damped elastic pole of the final loop and the gain drift over the last 15 s.
    The title gives the open-loop flutter Mach and the plant's unstable pole pair.  With
    a transient map: a second table of adaptive / nominal accelerometer RMS per (Γ_x
    scale, ν_x).

    Parameters
    ----------
    r : dict
        The ``runs`` of :func:`ocmsweep.workflows.suppression.flutter_suppression` with
        ``simulate=True``: ``open_loop`` (``flutter_mach``, ``unstable_pair``
        ``{"re", "im"}``), ``cases`` (each with ``name``, ``diverged``,
        ``accel_rms_last_15s``, ``max_flap_command_deg``, ``saturated_fraction``,
        ``least_damped_elastic_pole`` and ``gain_drift_last_15s``) and optionally
        ``transient_map`` (``gamma_scale``, ``nu_x``, ``accel_rms``, ``reference_rms``).

    Returns
    -------
    list of TableData
        The runs table, and the transient-map table when ``r`` has one.

    Examples
    --------
    A hand-made ``runs`` dict with the numbers of docs/flutter_suppression.md (the
    shipped config, rounded):

    >>> r = {"open_loop": {"flutter_mach": 0.7901, "unstable_pair": {"re": 0.185, "im": 39.9}},
    ...      "cases": [
    ...          {"name": "tracking_only", "diverged": True, "accel_rms_last_15s": 4.51,
    ...           "max_flap_command_deg": 0.0, "saturated_fraction": 0.0,
    ...           "least_damped_elastic_pole": {"re": 0.185, "im": 39.9},
    ...           "gain_drift_last_15s": None},
    ...          {"name": "nominal_flutter", "diverged": False, "accel_rms_last_15s": 0.0058,
    ...           "max_flap_command_deg": 4.0, "saturated_fraction": 0.012,
    ...           "least_damped_elastic_pole": {"re": -2.2, "im": 160.5},
    ...           "gain_drift_last_15s": None}]}
    >>> table, = suppression_run_tables(r)
    >>> table.title
    'Figs. 12-14: open-loop flutter Mach 0.7901, plant pair 0.185 ± 39.9j'
    >>> [c.header for c in table.columns][2]
    'accel RMS last window [m/s²]'
    >>> for row in table.rows:
    ...     print(row)
    ['tracking_only', 'yes', '4.51', '0', '0.000', '0.185 ± 39.9j', '-', '-', 'not checked']
    ['nominal_flutter', 'no', '0.0058', '4', '0.012', '-2.2 ± 160.5j', '-', '-', 'not checked']
    """
    def pole(p):
        return "-" if p["re"] is None else f"{p['re']:.4g} ± {abs(p['im']):.4g}j"

    ol = r["open_loop"]
    def row(c, name):
        return [name, "yes" if c["diverged"] else "no", num_text(c["accel_rms_last_15s"], ".4g"),
                num_text(c["max_flap_command_deg"], ".3g"),
                num_text(c["saturated_fraction"], ".3f"), pole(c["least_damped_elastic_pole"]),
                "-" if c["gain_drift_last_15s"] is None else num_text(c["gain_drift_last_15s"],
                                                                      ".3g"),
                num_text(1e3 * c["dt"], ".3g") if c.get("dt") is not None else "-",
                convergence_text(c.get("convergence"))]

    rows = [row(c, c["name"]) for c in r["cases"]]
    rows += [row(c, f"adaptive, Γ_x read as {c['reading']}") if "skipped" not in c else
             [f"adaptive, Γ_x read as {c['reading']}", "not run: " + c["skipped"]] + [""] * 8
             for c in r.get("readings", [])]
    L = SUPPRESSION_LABELS
    cols = [Column(L[k], csv, str) for k, csv in zip(RUN_COLUMNS, (
        "name", "diverged", "accel_rms_last_15s", "max_flap_command_deg", "saturated_fraction",
        "least_damped_elastic_pole", "gain_drift_last_15s", "dt", "convergence"))]
    title = (f"Figs. 12-14: open-loop flutter Mach {num_text(ol['flutter_mach'], '.4f')}, "
             f"plant pair {pole(ol['unstable_pair'])}")
    tables = [TableData(title, cols, rows)]
    tm = r.get("transient_map")
    if tm:
        cols = [Column("Γ_x scale", "gamma_scale")] + [
            Column(f"ν_x = {v:g}", f"nu_{v:g}", str) for v in tm["nu_x"]]
        conv = tm.get("converged") or [[True] * len(tm["nu_x"])] * len(tm["gamma_scale"])
        skip = tm.get("not_run") or [[False] * len(tm["nu_x"])] * len(tm["gamma_scale"])

        def cell(v, ok, nr):
            if nr:
                return "not run (budget)"
            ref = tm["reference_rms"]
            text = ("diverged" if v is None else f"{v / ref:.3f}" if ref else
                    f"{v:.3g} m/s² (reference RMS 0)")
            return text + ("" if ok else " NOT CONVERGED")

        rows = [[g] + [cell(v, ok, nr) for v, ok, nr in zip(row, crow, srow)]
                for g, row, crow, srow in zip(tm["gamma_scale"], tm["accel_rms"], conv, skip)]
        tables.append(TableData("transient map: adaptive / nominal accel RMS, last 15 s", cols,
                                rows))
    return tables
