"""Command-line conventions (docs/cli.md): shared options, formats, piped tables, names, schema."""

import csv
import io
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from conftest import CONFIGS
from typer.main import get_command
from typer.testing import CliRunner

import ocmsweep
from ocmsweep.cli import app
from ocmsweep.cli._progress import Reporter

runner = CliRunner()
ROOT = get_command(app)
COMMANDS = {name: cmd for name, cmd in ROOT.commands.items() if name != "model"}
COMMANDS["model export"] = ROOT.commands["model"].commands["export"]


def _params(cmd):
    return {p.name: p for p in cmd.params}


def test_version_and_short_help():
    for flag in ("--version", "-V"):
        res = runner.invoke(app, [flag])
        assert res.exit_code == 0 and res.stdout.strip() == f"ocmsweep {ocmsweep.__version__}"
    res = runner.invoke(app, ["-h"])
    assert res.exit_code == 0 and "region" in res.stdout
    res = runner.invoke(app, ["region", "-h"])
    assert res.exit_code == 0 and "--jobs" in res.stdout


def test_command_summaries_are_whole_sentences():
    for name, cmd in COMMANDS.items():
        summary = cmd.get_short_help_str(limit=300)
        assert summary.count("(") == summary.count(")"), (name, summary)   # not cut at "Eqs."


SHARED = {"jobs": 2, "out": Path("results"), "progress": True, "json_out": False, "fmt": None,
          "no_plot": False, "backend": "loky", "scheduler": None, "chunk_size": None,
          "resume": False}
EXPECTED = {   # which shared options each command has (where they mean something)
    "region": set(SHARED), "delay-margin": set(SHARED), "flutter": set(SHARED),
    "transient": set(SHARED),
    "simulate": {"jobs", "out", "progress", "json_out", "fmt", "no_plot"},
    "verify": {"jobs", "out", "progress", "json_out", "fmt"},
    "lyapunov": {"jobs", "out", "progress", "json_out", "fmt"},
    "flutter-suppression": {"out", "progress", "json_out", "fmt"},
    "tune": {"jobs", "out", "progress", "json_out", "fmt", "no_plot"},
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_shared_options_same_names_and_defaults(name):
    params = _params(COMMANDS[name])
    assert EXPECTED[name] <= set(params), EXPECTED[name] - set(params)
    for key in EXPECTED[name]:
        default = params[key].default
        default = getattr(default, "value", default)
        assert default == SHARED[key], (name, key, default)
    flags = {key: params[key].opts for key in EXPECTED[name]}
    assert flags.get("jobs", ["--jobs"])[0] == "--jobs" and flags["out"][0] == "--out"
    shown = runner.invoke(app, [*name.split(), "--help"], env={"COLUMNS": "200"}).stdout
    if "fmt" in params:
        assert "table|csv|json" in shown
        assert runner.invoke(app, [*name.split(), "c.yaml", "--format", "xml"]).exit_code == 2
    if "backend" in params:
        assert "loky|dask" in shown


def test_method_is_a_choice():
    shown = runner.invoke(app, ["delay-margin", "--help"], env={"COLUMNS": "200"}).stdout
    assert "auto|pencil|frequency" in shown
    res = runner.invoke(app, ["delay-margin", str(CONFIGS / "scalar.yaml"), "--method", "magic"])
    assert res.exit_code == 2


def test_jobs_zero_is_refused(tmp_path):
    res = runner.invoke(app, ["lyapunov", str(CONFIGS / "scalar.yaml"), "--jobs", "0",
                              "--out", str(tmp_path)])
    assert res.exit_code == 2 and not list(tmp_path.iterdir())


def test_json_contradicting_format_is_one_line(tmp_path):
    res = runner.invoke(app, ["region", str(CONFIGS / "scalar.yaml"), "--json", "--format", "csv",
                              "--out", str(tmp_path)])
    assert res.exit_code == 2
    assert res.stderr.strip().splitlines() == ["error: --format: --json contradicts --format csv"]


def test_cli_import_is_lazy():
    """``--help`` and usage errors must not import numpy/scipy (measured in benchmarks/run.py)."""
    code = ("import sys, ocmsweep.cli; "
            "print(sorted(m for m in ('numpy', 'scipy', 'h5py', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ---- tables, CSV, files -----------------------------------------------------------------

LONG = """
name: long_names
model: {A: [[1, 2], [1, 0.5]], B: [[1], [0]], C: [[0, 1]]}
plant: {perturbation: {delta_A: 0.05, delta_B: -0.05, delta_C: -0.05}}
simulation:
  defaults: {gamma_x: 1.0e4, gamma_y: 1.0e4, x0: [10.0, -1.0], t_final: 0.5, record_every: 5}
  cases:
    - {name: model_reference_adaptive_control_without_modification, nu: 0.0}
    - {name: optimal_control_modification_with_a_rather_long_name, nu: 0.1}
"""


def test_piped_table_is_full_width(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(textwrap.dedent(LONG))
    res = runner.invoke(app, ["simulate", str(cfg), "--out", str(tmp_path / "o"), "--no-plot"])
    assert res.exit_code == 0, res.output
    assert "model_reference_adaptive_control_without_modification" in res.stdout
    assert "…" not in res.stdout
    assert max(len(line) for line in res.stdout.splitlines()) > 120


def test_no_empty_scenario_column(tmp_path):
    res = runner.invoke(app, ["region", str(CONFIGS / "two_state.yaml"), "--out", str(tmp_path),
                              "--no-plot"])
    assert res.exit_code == 0
    header = next(line for line in res.stdout.splitlines() if "baseline" in line)
    assert header.split()[:2] == ["┃", "baseline"]            # first column: no "scenario —"
    res = runner.invoke(app, ["region", str(CONFIGS / "two_state_ltr.yaml"), "--out",
                              str(tmp_path), "--no-plot"])
    header = next(line for line in res.stdout.splitlines() if "baseline" in line)
    assert header.split()[:2] == ["┃", "rho"]                 # an extra axis: its own column


def test_csv_matches_json(tmp_path):
    args = ["region", str(CONFIGS / "two_state_perturbations.yaml"), "--out", str(tmp_path),
            "--no-plot"]
    doc = json.loads(runner.invoke(app, args + ["--json"]).stdout)
    res = runner.invoke(app, args + ["--format", "csv"])
    assert res.exit_code == 0
    rows = list(csv.DictReader(io.StringIO(res.stdout)))
    assert len(rows) == len(doc["scenarios"]) == 6                 # 3 delta_A x 2 delta_B
    for row, sc in zip(rows, doc["scenarios"]):
        assert float(row["delta_A"]) == sc["params"]["delta_A"]
        assert json.loads(row["nu_diagonal_stable"]) == sc["nu_diagonal_stable"]
        assert float(row["observer_gain_norm"]) == sc["observer_gain_norm"]   # full precision
    assert res.stderr.strip() == f"wrote {tmp_path / 'two_state_perturbations.h5'}"


def test_every_file_written_is_listed(tmp_path):
    res = runner.invoke(app, ["region", str(CONFIGS / "two_state_ltr.yaml"), "--out", str(tmp_path),
                              "--no-progress"])
    assert res.exit_code == 0, res.output
    listed = {line.removeprefix("wrote ") for line in res.stdout.splitlines()
              if line.startswith("wrote ")}
    assert listed == {str(p) for p in tmp_path.iterdir()}
    assert len(listed) >= 2                                   # HDF5 and at least one figure


def test_delay_margin_nu_writes_what_it_computed(tmp_path):
    import h5py
    res = runner.invoke(app, ["delay-margin", str(CONFIGS / "scalar.yaml"), "--nu", "1",
                              "--nu", "3", "--out", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    with h5py.File(tmp_path / "scalar_delay_nu.h5") as f:
        td = f["delay_margin"][()]
    assert list(td) == [p["delay_margin"] for p in doc["points"]]
    # Scalar system, nu = 1: t_d = 0.141325 s (configs/scalar_sim.yaml, docs/delay_margins.md).
    assert doc["points"][0]["delay_margin"] == pytest.approx(0.141325, abs=1e-6)
    assert not (tmp_path / "scalar_delay.h5").exists()        # the full sweep's file untouched


def test_shipped_config_names_equal_file_stems():
    for path in sorted(CONFIGS.glob("*.yaml")):
        assert yaml.safe_load(path.read_text())["name"] == path.stem, path


def test_schema_command(tmp_path):
    from ocmsweep.config.spec import parse_config
    res = runner.invoke(app, ["schema"])
    assert res.exit_code == 0
    schema = json.loads(res.stdout)
    assert schema["title"] == "ocmsweep config"                   # not pydantic's "Config"
    assert {"name", "model", "sweep"} <= set(schema["properties"])
    assert schema.get("additionalProperties") is False            # extra="forbid", as the loader
    res = runner.invoke(app, ["schema", "--out", str(tmp_path / "s.json")])
    assert json.loads((tmp_path / "s.json").read_text()) == schema
    # Every shipped config validates against it, read as an editor reads YAML 1.2 (where
    # ``1.0e3`` is a number; PyYAML's YAML 1.1 would give the string "1.0e3").
    import re

    import jsonschema

    class Yaml12(yaml.SafeLoader):
        pass

    Yaml12.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$|^[-+]?\.(inf|Inf|INF)$"
                   r"|^\.(nan|NaN|NAN)$"), list("-+0123456789."))
    for path in sorted(CONFIGS.glob("*.yaml")):
        data = yaml.load(path.read_text(), Loader=Yaml12)
        parse_config(data, base_dir=CONFIGS)
        jsonschema.validate(data, schema)


# ---- progress ------------------------------------------------------------------------------

def test_plain_progress_is_throttled():
    buf = io.StringIO()
    rep = Reporter("region", interval=3600.0, stream=buf, terminal=False)
    for k in range(1, 22):
        rep(k, 21)
    rep.status("writing x.h5")
    assert buf.getvalue() == ""                      # short runs print nothing when piped
    rep = Reporter("region", interval=0.0, stream=buf, terminal=False)
    rep(5, 21)
    rep.status("plotting")
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("region, 5/21 (24%), ETA ") and lines[1].endswith("plotting")


def test_json_stdout_has_nothing_but_json(tmp_path):
    res = runner.invoke(app, ["region", str(CONFIGS / "two_state.yaml"), "--out", str(tmp_path),
                              "--json"])
    assert res.exit_code == 0
    json.loads(res.stdout)


def test_simulate_jobs_do_not_change_results(tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(textwrap.dedent(LONG))
    docs = []
    for jobs in ("1", "2"):
        res = runner.invoke(app, ["simulate", str(cfg), "--out", str(tmp_path / jobs), "--json",
                                  "--no-plot", "--jobs", jobs])
        assert res.exit_code == 0, res.output
        doc = json.loads(res.stdout)
        doc.pop("files")
        docs.append(doc)
    assert docs[0] == docs[1]


@pytest.mark.parametrize("n_points, limit", [(79, 40), (121, 40), (41, 40), (40, 40), (7, 3)])
def test_delay_table_row_limit(n_points, limit):
    """At most ``limit`` rows, evenly spaced, the first point always shown, and a note
    whenever points were left out (79 points once gave 79 rows, 121 gave 41)."""
    from ocmsweep.workflows.delay_margin import delay_tables
    pts = [{"params": {}, "nu_x": float(i), "nu_y": float(i), "delay_margin": 0.1,
            "omega": 1.0, "status": "finite"} for i in range(n_points)]
    s = {"name": "t", "delay_at": "both", "method": "pencil", "points": pts}
    (table,), notes = delay_tables(s, limit=limit)
    assert len(table.rows) <= limit and table.rows[0][0] == 0.0
    assert len(table.rows) >= limit // 2
    assert bool(notes) == (len(table.rows) < n_points)
