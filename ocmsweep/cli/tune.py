"""``ocmsweep tune CONFIG.yaml``: parse arguments, call the workflow."""

from __future__ import annotations

from typing import Optional

import typer

from . import app
from ._common import (JOBS, OUT, ConfigArg, FormatOpt, JobsOpt, JsonOpt, NoPlotOpt, OutOpt,
                      ProgressOpt, user_errors)

__all__ = ["tune_cli", "tune_tables"]

_MAX_ROWS = 40


@app.command("tune", short_help="Choose ν with worst-case guarantees over a box of plant "
                                 "perturbations (robust stable set, worst-case t_d, tracking).")
def tune_cli(config: ConfigArg, out: OutOpt = OUT, jobs: JobsOpt = JOBS,
             json_out: JsonOpt = False, fmt: FormatOpt = None, no_plot: NoPlotOpt = False,
             progress: ProgressOpt = True) -> None:
    """Robust design of ν over the config's tune.perturbations box (docs/tune.md).

    The robust stable set of ν with the worst δ at each end, the worst-case delay margin
    t_d (s) and tracking error at every candidate, the recommended ν on the Pareto front,
    and (with tune.check) the adaptive law simulated there on the worst-case plant.
    Writes NAME_tune.h5 and NAME_tune.png.
    \f
    Calls :func:`ocmsweep.workflows.tune.tune` and prints :func:`tune_tables` of its
    summary (or the summary itself with ``--format json``).  Exit status 1 after the
    output when no candidate meets ``tune.require`` or the simulation of the
    recommendation disagrees with the prediction.

    Examples
    --------
    In a shell::

        $ ocmsweep tune configs/two_state_tune.yaml --out results

    >>> import json, pathlib, tempfile
    >>> import yaml
    >>> from typer.testing import CliRunner
    >>> from ocmsweep.cli import app
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> cfg = {"name": "tiny", "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]],
    ...                                  "C": [[0, 1]]},
    ...        "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...                 "nu": [0.1, 1.0], "search": {"audit": 4}}}
    >>> _ = (out / "tiny.yaml").write_text(yaml.safe_dump(cfg))
    >>> res = CliRunner().invoke(app, ["tune", str(out / "tiny.yaml"), "--out", str(out),
    ...                                "--json", "--jobs", "1", "--no-plot"])
    >>> res.exit_code
    0
    >>> s = json.loads(res.stdout)
    >>> round(s["robust_nu_stable"][0][1], 10), s["boundaries"][0]["worst_delta"]
    (1.3339998038, {'delta_A': 0.1, 'delta_C': -0.05})
    """
    from ._output import emit, resolve_format
    from ._progress import reporter

    with user_errors():
        f = resolve_format(fmt, json_out)
        from ..workflows.tune import tune

        with reporter("tune", enabled=progress) as rep:
            run = tune(config=config, out_dir=out, jobs=jobs, plot=not no_plot, progress=rep,
                       status=rep.status)
        tables, notes = tune_tables(run.summary, limit=_MAX_ROWS if f.value == "table" else None,
                                    result=run.result)
        emit(f, summary=run.summary, tables=tables, notes=notes,
             files=[run.h5_path, *run.png_paths])
    s = run.summary
    req = s["requirement"]
    if not req["satisfied"] and (req["delay_margin"] is not None or req["tracking"] is not None
                                 or not s["robust_nu_stable"]):
        typer.echo(f"error: tune.require: {req['message']}", err=True)
        raise typer.Exit(code=1)
    if s["verification"] is not None and s["verification"]["verdict"] != "agrees":
        typer.echo("error: tune.check: the simulation of the recommendation disagrees with "
                   "the prediction", err=True)
        raise typer.Exit(code=1)


def tune_tables(s: dict, limit: Optional[int] = None, result=None):
    """The tune summary as tables: the robust set, the candidates, the recommendation.

    Parameters
    ----------
    s : dict
        The summary of :func:`ocmsweep.workflows.tune.tune_summary`.
    limit : int, optional
        Show about ``limit`` evenly spaced candidates (default: all).
    result : TuneResult, optional
        The result (its candidates make the second table); without it only the robust set
        and the recommendation are shown.

    Returns
    -------
    tables : list of TableData
    notes : list of str
        The requirement, the certification and the verification in sentences.

    Examples
    --------
    >>> from ocmsweep.workflows.tune import tune
    >>> from ocmsweep.config.spec import parse_config
    >>> cfg = parse_config({"name": "t",
    ...     "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
    ...     "tune": {"perturbations": {"delta_A": [0.0, 0.1], "delta_C": -0.05},
    ...              "nu": [0.1, 1.0], "search": {"audit": 4}}})
    >>> run = tune(config=cfg, jobs=1, write=False, plot=False)
    >>> tables, notes = tune_tables(run.summary, result=run.result)
    >>> [t.title for t in tables]
    ['t: robust stable set of nu (every plant of the box)', 't: worst cases over the box per candidate nu', 't: recommendation']
    """
    from ._output import Column, TableData, num_text

    keys = sorted({k for b in s["boundaries"] for k in b["worst_delta"]})
    iv = TableData(f"{s['name']}: robust stable set of nu (every plant of the box)",
                   [Column("ν end", "nu", lambda v: num_text(v, ".8g")),
                    Column("side", "side", str), Column("found at", "source", str),
                    Column("grid only", "nu_grid", lambda v: num_text(v, ".8g"))]
                   + [Column(f"worst {k}", f"worst_{k}") for k in keys],
                   [[b["nu"], b["side"], b["source"], b["nu_grid"]]
                    + [b["worst_delta"].get(k) for k in keys] for b in s["boundaries"]])
    tables = [iv]
    if result is not None:
        cands = result.candidates
        shown = cands if limit is None or len(cands) <= limit else cands[:: -(-len(cands) // limit)]
        pareto = {result.candidates[i].nu for i in result.pareto}
        tables.append(TableData(
            f"{s['name']}: worst cases over the box per candidate nu",
            [Column("ν", "nu", lambda v: num_text(v, ".4g")),
             Column("robust", "robust_stable"),
             Column("worst t_d [s]", "worst_delay_margin"),
             Column("worst tracking", "worst_tracking"),
             Column("nominal tracking", "tracking_nominal"),
             Column("Pareto", "pareto")],
            [[c.nu, c.robust_stable, c.delay_margin, c.tracking, c.tracking_nominal,
              c.nu in pareto] for c in shown]))
    b = s["best"]
    if b is not None:
        wd = ", ".join(f"{k}={v:g}" for k, v in b["worst_delta"].items())
        tables.append(TableData(
            f"{s['name']}: recommendation",
            [Column("ν", "nu", lambda v: num_text(v, ".6g")),
             Column("worst t_d [s]", "delay_margin", lambda v: "∞" if v is None else num_text(v)),
             Column("worst δ (t_d)", "worst_delta", str),
             Column("worst tracking", "tracking", lambda v: "∞" if v is None else num_text(v)),
             Column("worst max Re λ [1/s]", "worst_abscissa"),
             Column("ν / nearest end", "boundary_ratio")],
            [[b["nu"], b["delay_margin"], wd, b["tracking"], b["worst_abscissa"],
              b["boundary_ratio"]]]))
    notes = [f"requirement: {s['requirement']['message']}"]
    c = s["certification"]
    notes.append(f"search: {c['method']}; {c['evaluations']} exact stable sets")
    notes.append(f"certified: {c['certified']}")
    notes.append(f"sampled: {c['sampled']}")
    notes.append(f"denser grid: {c['denser_grid']}")
    v = s["verification"]
    if v is not None:
        notes.append(f"check in time (finite Γ, ν = {v['nu']:.6g}, worst-case plant, "
                     f"τ = {v['tau']:g} s, {v['t_final']:g} s): growth rate "
                     f"{num_text(v['growth_rate'])} 1/s, predicted "
                     f"{'stable' if v['predicted_stable'] else 'unstable'} (max Re λ = "
                     f"{num_text(v['predicted_abscissa'])} 1/s), measured "
                     f"{'stable' if v['measured_stable'] else 'unstable'}: {v['verdict']}")
    elif s.get("verification_note"):
        notes.append(f"check in time: none ({s['verification_note']})")
    return tables, notes
