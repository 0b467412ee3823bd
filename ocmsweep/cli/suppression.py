"""``ocmsweep flutter-suppression CONFIG.yaml``: parse arguments, call the workflow."""

from __future__ import annotations

from . import app
from ._common import (OUT, ConfigArg, FormatOpt, JsonOpt, OutOpt, ProgressOpt, fmt_interval,
                      user_errors)

__all__ = ["flutter_suppression_cli", "suppression_tables"]


@app.command("flutter-suppression",
             short_help="Sections IV.B-V: tracking + flutter LQG and OCM's exact stable ν_x set.")
def flutter_suppression_cli(config: ConfigArg, out: OutOpt = OUT, json_out: JsonOpt = False,
                            fmt: FormatOpt = None, progress: ProgressOpt = True) -> None:
    """Sections IV.B-V on gtm_like: tracking + flutter LQG, and the exact stable ν_x set of OCM.

    The config needs model/plant builtin: gtm_like and a suppression section.  Writes
    NAME_suppression.h5.
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.suppression import flutter_suppression

        with reporter("flutter-suppression", enabled=progress) as rep:
            rep.status("designing and solving")
            run = flutter_suppression(config=config, out_dir=out)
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
