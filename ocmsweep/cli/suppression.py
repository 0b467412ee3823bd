"""``ocmsweep flutter-suppression CONFIG.yaml``: parse arguments, call the workflow."""

from __future__ import annotations

from typing import Annotated

import typer

from . import app
from ._common import (OUT, ConfigArg, FormatOpt, JsonOpt, OutOpt, ProgressOpt, fmt_interval,
                      user_errors)

__all__ = ["flutter_suppression_cli", "suppression_tables", "suppression_run_tables"]

SimulateOpt = Annotated[bool, typer.Option(
    "--simulate", help="Also run the three cases of Figs. 12-14 (suppression.runs): HDF5, PNGs; "
                       "--json then prints {open_loop, cases}.")]


@app.command("flutter-suppression",
             short_help="Sections IV.B-V: tracking + flutter LQG and OCM's exact stable ν_x set.")
def flutter_suppression_cli(config: ConfigArg, out: OutOpt = OUT, json_out: JsonOpt = False,
                            fmt: FormatOpt = None, progress: ProgressOpt = True,
                            simulate: SimulateOpt = False) -> None:
    """Sections IV.B-V on gtm_like: tracking + flutter LQG, and the exact stable ν_x set of OCM.

    The config needs model/plant builtin: gtm_like and a suppression section.  Writes
    NAME_suppression.h5; with --simulate also NAME_suppression_runs.h5 and the figures
    NAME_fig12_tracking_only.png, NAME_fig13_nominal_flutter.png, NAME_fig14_adaptive.png.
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
            run = flutter_suppression(config=config, out_dir=out, simulate=simulate)
        if simulate:
            emit(f, summary=run.runs, tables=suppression_run_tables(run.runs), notes=[],
                 files=[run.h5_path, run.runs_h5_path, *run.figures])
            return
        tables, notes = suppression_tables(run.summary)
        emit(f, summary=run.summary, tables=tables, notes=notes, files=[run.h5_path])


def suppression_tables(s: dict):
    """Key numbers as a two-column table; the ν_x axis as a second table."""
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
    """The three runs of Figs. 12-14 as one table (and the transient map, if any)."""
    from ._output import Column, TableData, num_text

    def pole(p):
        return "-" if p["re"] is None else f"{p['re']:.4g} ± {abs(p['im']):.4g}j"

    ol = r["open_loop"]
    rows = [[c["name"], "yes" if c["diverged"] else "no", num_text(c["accel_rms_last_15s"], ".4g"),
             num_text(c["max_flap_command_deg"], ".3g"), num_text(c["saturated_fraction"], ".3f"),
             pole(c["least_damped_elastic_pole"]),
             "-" if c["gain_drift_last_15s"] is None else num_text(c["gain_drift_last_15s"], ".3g")]
            for c in r["cases"]]
    cols = [Column("run", "name", str), Column("diverged", "diverged", str),
            Column("accel RMS last 15 s [m/s²]", "accel_rms_last_15s", str),
            Column("max flap command [deg]", "max_flap_command_deg", str),
            Column("saturated fraction", "saturated_fraction", str),
            Column("least-damped elastic pole", "least_damped_elastic_pole", str),
            Column("gain drift last 15 s", "gain_drift_last_15s", str)]
    title = (f"Figs. 12-14: open-loop flutter Mach {num_text(ol['flutter_mach'], '.4f')}, "
             f"plant pair {pole(ol['unstable_pair'])}")
    tables = [TableData(title, cols, rows)]
    tm = r.get("transient_map")
    if tm:
        cols = [Column("Γ_x scale", "gamma_scale")] + [
            Column(f"ν_x = {v:g}", f"nu_{v:g}", str) for v in tm["nu_x"]]
        rows = [[g] + [("diverged" if v is None else f"{v / tm['reference_rms']:.3f}") for v in row]
                for g, row in zip(tm["gamma_scale"], tm["accel_rms"])]
        tables.append(TableData("transient map: adaptive / nominal accel RMS, last 15 s", cols,
                                rows))
    return tables
