"""``ocmsweep flutter-suppression CONFIG.yaml``: parse arguments, call the workflow."""

from __future__ import annotations

from typing import Annotated

import typer

from . import app
from ._common import (JOBS, OUT, ConfigArg, FormatOpt, JobsOpt, JsonOpt, NoCheckOpt, OutOpt,
                      ProgressOpt, convergence_text, fmt_interval, user_errors)

__all__ = ["flutter_suppression_cli", "suppression_tables", "suppression_run_tables"]

SimulateOpt = Annotated[bool, typer.Option(
    "--simulate", help="Also run the three cases of Figs. 12-14 (suppression.runs): HDF5, PNGs; "
                       "--json then prints {open_loop, cases}.")]


@app.command("flutter-suppression",
             short_help="Sections IV.B-V: tracking + flutter LQG and OCM's exact stable ν_x set.")
def flutter_suppression_cli(config: ConfigArg, out: OutOpt = OUT, json_out: JsonOpt = False,
                            fmt: FormatOpt = None, progress: ProgressOpt = True,
                            simulate: SimulateOpt = False, jobs: JobsOpt = JOBS,
                            no_check: NoCheckOpt = False) -> None:
    """Sections IV.B-V on gtm_like: tracking + flutter LQG, and the exact stable ν_x set of OCM.

    The config needs model/plant builtin: gtm_like and a suppression section.  Writes
    NAME_suppression.h5; with --simulate also NAME_suppression_runs.h5 and the figures
    NAME_fig12_tracking_only.png, NAME_fig13_nominal_flutter.png, NAME_fig14_adaptive.png.
    \f
    Calls :func:`ocmsweep.workflows.suppression.flutter_suppression` and prints
    :func:`suppression_tables` of its summary; with ``--simulate`` it prints
    :func:`suppression_run_tables` of the runs instead (``--format json``: the summary,
    or ``{open_loop, cases[, transient_map]}`` with ``--simulate``).  With ``--simulate``
    the figures also include ``NAME_accel_last_window.png`` and, when
    ``suppression.runs.map`` is set, ``NAME_transient_map.png``.

    Examples
    --------
    In a shell::

        $ ocmsweep flutter-suppression configs/gtm_suppression.yaml --out results
        $ ocmsweep flutter-suppression configs/gtm_suppression.yaml --simulate --json

    The shipped config (about 10 s): the exact stable set of Eq. (50) is ν_x > 5.73369:

    >>> from typer.testing import CliRunner                           # doctest: +SKIP
    >>> from ocmsweep.cli import app                                   # doctest: +SKIP
    >>> res = CliRunner().invoke(app, ["flutter-suppression",          # doctest: +SKIP
    ...                                "configs/gtm_suppression.yaml", "--json"])
    >>> import json; json.loads(res.stdout)["nu_x_stable"]             # doctest: +SKIP
    [[5.733686298861531, None]]

    A config without a ``suppression`` section is refused at once:

    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> res = CliRunner().invoke(app, ["flutter-suppression", "configs/scalar.yaml"])
    >>> print(res.exit_code, res.stderr, end="")
    2 error: suppression: missing suppression section
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.suppression import flutter_suppression

        with reporter("flutter-suppression", enabled=progress) as rep:
            rep.status("designing and solving")
            if simulate:
                rep.status("designing, solving and simulating the three runs")
            run = flutter_suppression(config=config, out_dir=out, simulate=simulate, jobs=jobs,
                                      check=not no_check)
        if simulate:
            emit(f, summary=run.runs, tables=suppression_run_tables(run.runs), notes=[],
                 files=[run.h5_path, run.runs_h5_path, *run.figures])
            return
        tables, notes = suppression_tables(run.summary)
        emit(f, summary=run.summary, tables=tables, notes=notes, files=[run.h5_path])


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
    from ._output import Column, TableData, num_text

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
    >>> for row in table.rows:
    ...     print(row)
    ['tracking_only', 'yes', '4.51', '0', '0.000', '0.185 ± 39.9j', '-', '-', 'not checked']
    ['nominal_flutter', 'no', '0.0058', '4', '0.012', '-2.2 ± 160.5j', '-', '-', 'not checked']
    """
    from ._output import Column, TableData, num_text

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
    cols = [Column("run", "name", str), Column("diverged", "diverged", str),
            Column("accel RMS last 15 s [m/s²]", "accel_rms_last_15s", str),
            Column("max flap command [deg]", "max_flap_command_deg", str),
            Column("saturated fraction", "saturated_fraction", str),
            Column("least-damped elastic pole", "least_damped_elastic_pole", str),
            Column("gain drift last 15 s", "gain_drift_last_15s", str),
            Column("dt [ms]", "dt", str), Column("converged", "convergence", str)]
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
            return (("diverged" if v is None else f"{v / tm['reference_rms']:.3f}")
                    + ("" if ok else " NOT CONVERGED"))

        rows = [[g] + [cell(v, ok, nr) for v, ok, nr in zip(row, crow, srow)]
                for g, row, crow, srow in zip(tm["gamma_scale"], tm["accel_rms"], conv, skip)]
        tables.append(TableData("transient map: adaptive / nominal accel RMS, last 15 s", cols,
                                rows))
    return tables
