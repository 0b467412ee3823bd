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
from ..io.hdf5 import atomic_path, check_targets, ensure_out_dir, write_suppression
from ..io.jsonenc import complex_number, intervals

__all__ = ["SuppressionRun", "flutter_suppression"]


@dataclass(frozen=True)
class SuppressionRun:
    """Summary (JSON-ready) and the written files.

    Attributes
    ----------
    summary : dict
        The analysis summary (exact stable ``nu_x`` set, poles).
    h5_path : Path or None
    runs : dict or None
        With ``simulate``: the JSON of the runs (``open_loop``, ``cases``; plus
        ``transient_map`` if ``suppression.runs.map`` is set).
    runs_h5_path : Path or None
    figures : tuple of Path
        PNGs of Figs. 12-14, the accelerometer comparison and the transient map.
    cases : tuple
        :class:`ocmsweep.suppression.runs.CaseResult` of the three runs (empty without
        ``simulate``).
    """

    summary: dict
    h5_path: Path | None
    runs: dict | None = None
    runs_h5_path: Path | None = None
    figures: tuple = ()
    cases: tuple = ()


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
    :mod:`ocmsweep.suppression.runs`), written to ``<name>_suppression_runs.h5`` and
    ``<name>_fig12_tracking_only.png`` … ``<name>_fig14_adaptive.png``.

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
        ``summary``: ``nu_x`` and ``spectral_abscissa`` [1/s] of A_cl∞ on the ``nu_x`` axis,
        the three least-damped ``elastic_poles_tracking_only`` and
        ``elastic_poles_nominal_flutter_control`` [1/s, rad/s], ``nominal_abscissa`` and
        ``reference_abscissa`` [1/s], ``nu_x_stable`` (exact stable intervals, ``None``
        upper bound = +inf) and ``nu_x_boundaries``; ``h5_path``; with ``simulate`` also
        ``runs``, ``runs_h5_path``, ``figures`` and ``cases``.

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
        summary, alpha = _analysis(cfg, design, ref, plant, nu)
        h5 = _write_analysis(cfg, out_dir, write, nu, alpha, summary)
        return SuppressionRun(summary=summary, h5_path=h5)
    # the linear analysis in a thread beside the runs' worker processes (LAPACK releases
    # the GIL; it would otherwise hold up the runs by its ~3-5 s)
    with ThreadPoolExecutor(max_workers=1) as pool:
        pending = pool.submit(_analysis, cfg, design, ref, plant, nu)
        out = _run_cases(cfg, design, ref, plant, jobs, check)
        summary, alpha = pending.result()
    h5 = _write_analysis(cfg, out_dir, write, nu, alpha, summary)
    return _simulate(cfg, out, plant, pp, common, h5, summary, out_dir, write)


def _analysis(cfg, design, ref, plant, nu):
    """The summary of the linear loop and the spectral abscissa of A_cl∞ on ``nu``."""
    from ..suppression import servo as S
    no_flutter = S.closed_loop(design, ref, plant, flutter_control=False)
    loop = S.closed_loop(design, ref, plant)
    stable = S.stable_nu_x(loop)
    alpha = np.array([np.linalg.eigvals(loop.matrix(v)).real.max() for v in nu])

    def poles(A):
        return [complex_number(z) for z in S.elastic_poles(A, plant)[:3]]

    summary = {
        "name": cfg.name,
        "nu_x": [float(v) for v in nu],
        "spectral_abscissa": [float(a) for a in alpha],
        "elastic_poles_tracking_only": poles(no_flutter.matrix(np.inf)),
        "elastic_poles_nominal_flutter_control": poles(loop.matrix(np.inf)),
        "nominal_abscissa": float(np.linalg.eigvals(loop.matrix(np.inf)).real.max()),
        "reference_abscissa": float(np.linalg.eigvals(ref.A_ref).real.max()),
        "nu_x_stable": intervals(stable.nu_intervals),
        "nu_x_boundaries": [float(b) for b in stable.nu_boundaries],
    }
    return summary, alpha


def _write_analysis(cfg, out_dir, write, nu, alpha, summary):
    if not write:
        return None
    target = ensure_out_dir(out_dir) / f"{cfg.name}_suppression.h5"
    with result_lock(target):                               # one writer per result
        return write_suppression(target, name=cfg.name, config_yaml=config_to_yaml(cfg),
                                 nu_x=nu, spectral_abscissa=alpha, summary=summary)


def _settings(cfg, check):
    from ..suppression import runs as R
    rs = cfg.suppression.runs
    return R.RunSettings(check=check, **{k: getattr(rs, k) for k in (
        "t_final", "dt", "amplitude_deg", "width", "t_start", "nu_x", "gamma_x_int",
        "gamma_x_elastic", "gamma_scale", "normalise", "limits", "window", "observer_input")})


def _run_cases(cfg, design, ref, plant, jobs, check):
    from ..sweeps.engine import Backend
    from ..sweeps.suppression import run_suppression_cases
    rs = cfg.suppression.runs
    return run_suppression_cases(
        design, ref, plant, _settings(cfg, check), readings=tuple(rs.readings),
        map_gamma_scale=rs.map.gamma_scale if rs.map is not None else (),
        map_nu_x=rs.map.nu_x if rs.map is not None else (),
        backend=Backend("loky", jobs=jobs), max_steps=cfg.resources.max_simulation_steps)


def _simulate(cfg, out, plant, pp, common, h5, summary, out_dir, write):
    from ..suppression import servo as S
    from ..io.suppression_runs import write_suppression_runs
    from ..models.ase.aircraft import flutter_mach

    cases, tmap = out.cases, out.transient_map
    fm = flutter_mach(pp.get("altitude_ft", common["altitude_ft"]),
                      pp.get("fuel_fraction", common["fuel_fraction"]),
                      n_modes=pp.get("n_modes", common["n_modes"]),
                      calibration=pp.get("calibration", common["calibration"]))
    ol = S.elastic_poles(plant.model.A, plant)
    runs = {
        "open_loop": {"flutter_mach": fm.mach,
                      "unstable_pair": {"re": float(ol[0].real), "im": float(ol[0].imag)}},
        "cases": [_case_json(c) for c in cases],
    }
    if out.readings:
        runs["readings"] = [dict(_case_json(c), reading=r) if c is not None else
                            {"reading": r, "name": "adaptive", "skipped": why}
                            for r, c, why in out.readings]
    if tmap is not None:
        g, nu, ratio = tmap.best
        runs["transient_map"] = {
            "gamma_scale": tmap.gamma_scale.tolist(), "nu_x": tmap.nu_x.tolist(),
            "accel_rms": [[_num(v) for v in row] for row in tmap.accel_rms],
            "not_run": np.isnan(tmap.accel_rms).tolist(),
            "converged": None if tmap.converged is None else tmap.converged.tolist(),
            "reference_rms": tmap.reference_rms,
            "best": {"gamma_scale": g, "nu_x": nu, "rms_ratio_to_nominal": _num(ratio)}}
    runs_h5, figs = None, ()
    if write:
        from ..plots.suppression import (FIGURE_NUMBERS, accel_comparison_figure, case_figure,
                                         transient_map_figure)
        od = ensure_out_dir(out_dir)
        runs_h5 = write_suppression_runs(od / f"{cfg.name}_suppression_runs.h5", name=cfg.name,
                                         config_yaml=config_to_yaml(cfg), cases=cases,
                                         summary=runs, transient_map=tmap)
        made = [(case_figure(c), f"fig{FIGURE_NUMBERS[c.name]}_{c.name}")
                for c in cases if c.run is not None]
        made.append((accel_comparison_figure(cases, window=cfg.suppression.runs.window), "accel_last_window"))
        if tmap is not None:
            made.append((transient_map_figure(tmap), "transient_map"))
        paths = []
        for fig, stem in made:
            p = od / f"{cfg.name}_{stem}.png"
            with atomic_path(p) as tmp:
                fig.savefig(tmp, dpi=110, format="png")
            paths.append(p)
        figs = tuple(paths)
    return SuppressionRun(summary=summary, h5_path=h5, runs=runs, runs_h5_path=runs_h5,
                          figures=figs, cases=cases)


def _num(v):
    v = float(v)
    return v if np.isfinite(v) else None


def _case_json(c) -> dict:
    return {"name": c.name, "diverged": bool(c.diverged),
            "accel_rms_last_15s": _num(c.accel_rms),
            "max_flap_command_deg": _num(c.max_flap_command_deg),
            "saturated_fraction": _num(c.saturated_fraction),
            "least_damped_elastic_pole": {"re": _num(c.least_damped_elastic_pole.real),
                                          "im": _num(c.least_damped_elastic_pole.imag)},
            "gain_drift_last_15s": None if c.gain_drift is None else _num(c.gain_drift),
            "dt": c.dt,
            "convergence": None if c.convergence is None else c.convergence.to_dict()}

