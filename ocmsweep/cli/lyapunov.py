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
    \f
    Calls :func:`ocmsweep.workflows.lyapunov.lyapunov`, writes its
    :func:`~ocmsweep.workflows.lyapunov.lyapunov_summary` atomically to
    ``NAME_lyapunov.json`` and prints :func:`lyapunov_tables` of it (or the summary with
    ``--format json``).

    Examples
    --------
    In a shell::

        $ ocmsweep lyapunov configs/two_state.yaml --out results

    The scalar system of Eqs. (19)-(21): the corrected Eq. (14) is feasible with
    ν_x ∈ (0, ∞), ν_y ∈ (0, c4 c5 / c6²) = (0, 6.8629) (docs/lyapunov_bounds.md), the
    paper's literal Eq. (14) is not, and A_cl∞ is stable for every ν:

    >>> import tempfile
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = tempfile.mkdtemp()
    >>> res = CliRunner().invoke(app, ["lyapunov", "configs/scalar.yaml", "--out", out,
    ...                                "--format", "csv", "--jobs", "1"])
    >>> res.exit_code
    0
    >>> print(res.stdout, end="")                        # doctest: +ELLIPSIS
    feasible,nu_x_range,nu_y_range,literal_feasible,asymptotic_nu_diagonal_stable
    true,"[0.0, null]","[0.0, 6.86291...]",false,"[[0.0, null]]"
    >>> print(res.stderr, end="")                        # doctest: +ELLIPSIS
    wrote .../scalar_lyapunov.json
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
    """One row per scenario (raw values; CSV keeps full precision); reasons as notes.

    Columns: one per extra sweep axis, then the corrected reading of Eq. (14) (feasible,
    infeasible or not computed), its ν_x and ν_y ranges, the paper's literal Eq. (14), and
    the exact stable ν intervals of A_cl∞ (Eq. 18) on the diagonal ν_x = ν_y.

    Parameters
    ----------
    s : dict
        The summary of :func:`ocmsweep.workflows.lyapunov.lyapunov_summary`: ``name`` and
        ``scenarios``, each with ``params``, ``feasible``, ``nu_x_range``, ``nu_y_range``
        (``[lo, hi]``, ``hi`` ``None``: ∞; ``None``: empty), ``reason``, ``literal`` and
        ``asymptotic_nu_diagonal_stable``.

    Returns
    -------
    tables : list of TableData
        One table, titled ``"NAME: Lyapunov bounds (corrected reading of Eq. 14) vs
        A_cl∞"``.
    notes : list of str
        For each scenario where the corrected reading is not feasible: why.

    Examples
    --------
    The two-state system of Eq. (29) (Fig. 6(b) perturbation): the Lyapunov conditions
    cannot be met, while A_cl∞ is stable up to ν = 1.17674:

    >>> from ocmsweep.workflows.lyapunov import lyapunov, lyapunov_summary
    >>> summary = lyapunov_summary(lyapunov(config="configs/two_state.yaml", jobs=1))
    >>> (table,), notes = lyapunov_tables(summary)
    >>> [c.fmt(v) for c, v in zip(table.columns, table.rows[0])]
    ['infeasible', '—', '—', 'infeasible', '(0, 1.17674)']
    >>> print(notes[0])                                  # doctest: +ELLIPSIS
    infeasible — scenario: (14b') fails for every nu_x: c1 = 1 ≤ 2 c11 + c12 + c8 = 12.83; ...
    """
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
