"""``ocmsweep lyapunov CONFIG.yaml``: parse arguments, call :func:`ocmsweep.workflows.lyapunov`."""

from __future__ import annotations

from pathlib import Path

from . import app
from ._common import (JOBS, OUT, ConfigArg, FormatOpt, JobsOpt, JsonOpt, OutOpt, ProgressOpt,
                      fmt_interval, user_errors)

__all__ = ["lyapunov_cli", "lyapunov_tables"]


@app.command("lyapunov", short_help="Lyapunov bounds on ν (Eqs. 8-14) beside the exact intervals.")
def lyapunov_cli(config: ConfigArg, out: OutOpt = OUT, jobs: JobsOpt = JOBS,
                 json_out: JsonOpt = False, fmt: FormatOpt = None,
                 progress: ProgressOpt = True) -> None:
    """Lyapunov bounds on ν (corrected reading of Eq. 14) beside the exact asymptotic intervals.

    Writes NAME_lyapunov.json (the summary) under --out.
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..io.hdf5 import atomic_path, ensure_out_dir
        from ..io.jsonenc import dumps
        from ..workflows.lyapunov import lyapunov, lyapunov_summary

        with reporter("lyapunov", enabled=progress) as rep:
            rep.status("computing")
            summary = lyapunov_summary(lyapunov(config=config, jobs=jobs))
            path = ensure_out_dir(out) / f"{summary['name']}_lyapunov.json"
            rep.status(f"writing {path}")
            with atomic_path(path) as tmp:
                Path(tmp).write_text(dumps(summary) + "\n")
        tables, notes = lyapunov_tables(summary)
        emit(f, summary=summary, tables=tables, notes=notes, files=[path])


def lyapunov_tables(s: dict):
    """One row per scenario (raw values; CSV keeps full precision); reasons as notes."""
    from ._output import Column, TableData, scenario_columns

    feas = lambda v: "not computed" if v is None else ("feasible" if v else "infeasible")  # noqa: E731
    rng = lambda v: "—" if v is None else fmt_interval(v)  # noqa: E731
    ivs = lambda v: " ∪ ".join(fmt_interval(iv) for iv in v) or "none"  # noqa: E731
    scols, scells = scenario_columns([sc["params"] for sc in s["scenarios"]])
    cols = scols + [Column("corrected Eq. 14", "feasible", feas),
                    Column("Lyapunov ν_x", "nu_x_range", rng),
                    Column("Lyapunov ν_y", "nu_y_range", rng),
                    Column("paper's Eq. 14", "literal_feasible", feas),
                    Column("asymptotic ν (diag.)", "asymptotic_nu_diagonal_stable", ivs)]
    rows, notes = [], []
    for cells, sc in zip(scells, s["scenarios"]):
        where = ", ".join(f"{c.header}={c.fmt(v)}" for c, v in zip(scols, cells)) or "scenario"
        if not sc["feasible"]:
            notes.append(f"{feas(sc['feasible'])} — {where}: {sc['reason']}")
        lit = sc.get("literal", {}).get("feasible") if sc.get("literal") else None
        rows.append(cells + [sc["feasible"], sc["nu_x_range"], sc["nu_y_range"], lit,
                             sc["asymptotic_nu_diagonal_stable"]])
    title = f"{s['name']}: Lyapunov bounds (corrected reading of Eq. 14) vs A_cl∞"
    return [TableData(title, cols, rows)], notes
