"""Ordinary bad input ends in ONE line ``error: <key>: <problem>`` and exit status 2 (never
a traceback, a usage block or a warning), and input that would otherwise be silently
accepted or ignored is refused.

Every case runs through typer's CliRunner; the stderr-is-exactly-one-line contract is also
checked on real subprocesses (the console script's ``main()``), where Python warnings and
typer's own error rendering would otherwise show.
"""

import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import pytest
import yaml
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.errors import ConfigError
from ocmsweep.sweeps import engine
from ocmsweep.sweeps.engine import Backend, check_scheduler, n_workers, run_chunks

runner = CliRunner()

SCALAR = {"name": "s", "model": {"A": [[1.0]], "B": [[-3.0]], "C": [[1.0]]},
          "sweep": {"nu_x": {"log": [0.1, 10.0], "num": 5}, "nu_y": {"log": [0.1, 10.0], "num": 5}}}

GOLAND = yaml.safe_load((CONFIGS / "goland.yaml").read_text())
SUPPRESSION = yaml.safe_load((CONFIGS / "gtm_suppression.yaml").read_text())


def _cfg(tmp_path, data, name="c.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def _one_error_line(res, key):
    """Exit 2, stderr exactly one line starting ``error: <key>:``, nothing on stdout."""
    assert res.exit_code == 2, (res.exit_code, res.output)
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"error: {key}: "), lines[0]
    assert "Traceback" not in res.output
    return lines[0]


# --- class 4: tracebacks on ordinary bad input ---------------------------------------------

def test_300_character_name(tmp_path):
    cfg = _cfg(tmp_path, {**SCALAR, "name": "a" * 300})
    res = runner.invoke(app, ["region", str(cfg), "--out", str(tmp_path / "o"), "--no-plot"])
    line = _one_error_line(res, "name")
    assert "300 characters" in line and len(line) < 300
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name", ["a/b", "../up", ".hidden", "-dash"])
def test_name_is_a_safe_file_stem(tmp_path, name):
    cfg = _cfg(tmp_path, {**SCALAR, "name": name})
    res = runner.invoke(app, ["region", str(cfg), "--out", str(tmp_path / "o"), "--no-plot"])
    _one_error_line(res, "name")
    assert not (tmp_path / "o").exists()


def test_simulation_case_name_bounded(tmp_path):
    data = yaml.safe_load((CONFIGS / "scalar_sim.yaml").read_text())
    data["simulation"]["cases"][0]["name"] = "c" * 150
    res = runner.invoke(app, ["simulate", str(_cfg(tmp_path, data)), "--out", str(tmp_path / "o")])
    _one_error_line(res, "simulation.cases.0.name")


@pytest.mark.parametrize("address", ["notanaddress", "tcp://host:abc", "tcp://127.0.0.1:99999",
                                     "http://127.0.0.1:8786", "tcp://:8786", "tcp://a b:1"])
def test_malformed_scheduler_refused_before_use(tmp_path, address):
    cfg = _cfg(tmp_path, SCALAR)
    res = runner.invoke(app, ["region", str(cfg), "--out", str(tmp_path / "o"), "--backend",
                              "dask", "--scheduler", address, "--no-plot"])
    line = _one_error_line(res, "--scheduler")
    assert "expected tcp://HOST:PORT" in line
    assert not (tmp_path / "o").exists()           # refused before anything was created


def test_scheduler_check_accepts_real_addresses():
    for a in ("tcp://127.0.0.1:8786", "tcp://scheduler.example.org:8786", "tls://[::1]:8786"):
        assert check_scheduler(a) == a


def test_scheduler_without_dask_backend_is_refused(tmp_path):
    res = runner.invoke(app, ["region", str(_cfg(tmp_path, SCALAR)), "--out", str(tmp_path / "o"),
                              "--scheduler", "tcp://127.0.0.1:8786"])
    _one_error_line(res, "--scheduler")


def test_result_path_is_a_directory(tmp_path):
    (tmp_path / "o" / "s.h5").mkdir(parents=True)
    res = runner.invoke(app, ["region", str(_cfg(tmp_path, SCALAR)), "--out", str(tmp_path / "o")])
    assert "is a directory" in _one_error_line(res, "--out")
    assert not (tmp_path / "o" / "s.h5.partial").exists()     # refused before computing


def test_plot_path_is_a_directory(tmp_path):
    (tmp_path / "o" / "s_region.png").mkdir(parents=True)
    res = runner.invoke(app, ["region", str(_cfg(tmp_path, SCALAR)), "--out", str(tmp_path / "o")])
    assert "s_region.png" in _one_error_line(res, "--out")
    assert not (tmp_path / "o" / "s.h5").exists()             # nothing half-written


def test_delay_plot_path_is_a_directory(tmp_path):
    data = {**SCALAR, "sweep": {"diagonal": True, "nu_x": {"log": [0.1, 10.0], "num": 5}}}
    (tmp_path / "o" / "s_delay.png").mkdir(parents=True)
    res = runner.invoke(app, ["delay-margin", str(_cfg(tmp_path, data)), "--out", str(tmp_path / "o")])
    _one_error_line(res, "--out")
    assert not (tmp_path / "o" / "s_delay.h5").exists()


def test_partial_path_is_a_file(tmp_path):
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "s.h5.partial").write_text("not a folder")
    res = runner.invoke(app, ["region", str(_cfg(tmp_path, SCALAR)), "--out", str(tmp_path / "o"),
                              "--no-plot"])
    assert "is a file" in _one_error_line(res, "--out")
    assert (tmp_path / "o" / "s.h5.partial").read_text() == "not a folder"   # left alone


@pytest.mark.parametrize("nu_x, shown", [([1.0, float("nan")], "nan"), ([-1.0, 2.0], "-1.0"),
                                         ([0.5, None], "None"),
                                         ({"linear": [-1.0, 2.0], "num": 3}, "-1.0")])
def test_suppression_nu_x_must_be_finite_positive(tmp_path, nu_x, shown):
    data = {**SUPPRESSION, "suppression": {**SUPPRESSION["suppression"], "nu_x": nu_x}}
    res = runner.invoke(app, ["flutter-suppression", str(_cfg(tmp_path, data)), "--out",
                              str(tmp_path / "o")])
    line = _one_error_line(res, "suppression.nu_x")
    assert line.endswith(f"got {shown}")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, key", [
    (["region", "CFG", "--jobs", "abc"], "--jobs"),
    (["region", "CFG", "--bogus"], "--bogus"),
    (["region"], "CONFIG"),
    (["region", "CFG", "--out"], "--out"),
    (["lyapunov", "CFG", "--jobs", "abc"], "--jobs"),
    (["model", "export"], "CONFIG"),
])
def test_usage_errors_are_one_line(tmp_path, args, key):
    cfg = str(_cfg(tmp_path, SCALAR))
    res = runner.invoke(app, [cfg if a == "CFG" else a for a in args])
    _one_error_line(res, key)
    assert "Usage:" not in res.output and "╭" not in res.output    # no usage block, no box


def test_unknown_command_is_one_line():
    res = runner.invoke(app, ["regoin"])
    assert "No such command 'regoin'" in _one_error_line(res, "COMMAND")


def test_help_still_works():
    for args in (["--help"], ["region", "--help"], ["model", "export", "--help"]):
        res = runner.invoke(app, args)
        assert res.exit_code == 0 and "Usage" in res.stdout and res.stderr == "", args


def test_one_point_axes_plot_without_warnings(tmp_path):
    """A one-point ν axis gives the plot non-singular limits: matplotlib warns nothing."""
    from ocmsweep.workflows import region
    cfg = _cfg(tmp_path, {**SCALAR, "sweep": {"nu_x": [1.0], "nu_y": [1.0]}})
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        run = region(config=cfg, out_dir=tmp_path / "o", jobs=1)
    assert [str(w.message) for w in seen] == [] and run.png_paths


def _warning_app():
    """A root group like ``ocmsweep``'s with one command that warns, the way scipy does."""
    import typer
    from ocmsweep.cli._errors import OneLineErrors
    demo = typer.Typer(cls=OneLineErrors)

    @demo.command("warn")
    def _warn() -> None:
        warnings.warn("divide by zero encountered", RuntimeWarning)
        print("done")

    @demo.command("other")
    def _other() -> None:
        """A second command, so the app is a group."""
    return demo


def test_warnings_are_not_shown_by_the_cli():
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        res = runner.invoke(_warning_app(), ["warn"])
    assert res.exit_code == 0 and res.stdout == "done\n" and res.stderr == ""
    assert seen == []
    with warnings.catch_warnings(record=True) as control:        # the command does warn
        warnings.simplefilter("always")
        _warning_app().registered_commands[0].callback()
    assert len(control) == 1


# --- real subprocesses: stderr is exactly one line -----------------------------------------

def _ocmsweep(*args, cwd, env=None):
    code = "import sys; from ocmsweep.cli import main; sys.argv[0] = 'ocmsweep'; main()"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("case", ["long_name", "jobs_abc", "missing_config", "bad_scheduler",
                                  "unknown_option"])
def test_subprocess_stderr_is_exactly_one_line(tmp_path, case):
    cfg = str(_cfg(tmp_path, SCALAR))
    args = {"long_name": ["region", str(_cfg(tmp_path, {**SCALAR, "name": "n" * 300}, "l.yaml"))],
            "jobs_abc": ["region", cfg, "--jobs", "abc"],
            "missing_config": ["delay-margin"],
            "bad_scheduler": ["region", cfg, "--backend", "dask", "--scheduler", "tcp://h:x"],
            "unknown_option": ["flutter", cfg, "--nope"]}[case]
    proc = _ocmsweep(*args, "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("error: "), proc.stderr
    assert proc.stdout == ""
    assert not (tmp_path / "o").exists()


def test_subprocess_warnings_never_reach_stderr(tmp_path):
    """The console entry: a warning in the main process and in two loky workers prints nothing
    on stderr; PYTHONWARNINGS still shows them to a user who asks."""
    script = textwrap.dedent("""
        import sys, warnings
        from joblib import Parallel, delayed
        from ocmsweep.cli import app, main

        @app.command("warn-test")
        def warn_test() -> None:
            warnings.warn("main-process-warning", RuntimeWarning)
            Parallel(n_jobs=2)(delayed(warnings.warn)(f"worker-warning-{i}") for i in range(4))

        sys.argv = ["ocmsweep", "warn-test"]
        main()
    """)
    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONWARNINGS"}
    quiet = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                           env=env, timeout=120)
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stderr == ""
    loud = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env={**env, "PYTHONWARNINGS": "default"}, timeout=120)
    assert "main-process-warning" in loud.stderr and "worker-warning" in loud.stderr


def test_worker_process_warnings_are_silenced_too(tmp_path):
    """Loky workers inherit the silence (PYTHONWARNINGS); without it their warnings do show."""
    script = textwrap.dedent("""
        import sys, warnings
        from joblib import Parallel, delayed
        from ocmsweep.cli._errors import quiet_warnings
        ctx = quiet_warnings() if sys.argv[1] == "quiet" else __import__("contextlib").nullcontext()
        with ctx:
            Parallel(n_jobs=2)(delayed(warnings.warn)(f"worker-warning-{i}") for i in range(4))
    """)
    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONWARNINGS"}
    loud = subprocess.run([sys.executable, "-c", script, "loud"], capture_output=True, text=True,
                          env=env, timeout=120)
    quiet = subprocess.run([sys.executable, "-c", script, "quiet"], capture_output=True,
                           text=True, env=env, timeout=120)
    assert "worker-warning" in loud.stderr            # the control: workers do warn
    assert quiet.returncode == 0 and quiet.stderr == ""


# --- class 5: bad input silently accepted or ignored ---------------------------------------

@pytest.mark.parametrize("param, value, key", [("speed", "fast", "model.parameters"),
                                               ("mach", [0.5], "model.parameters.mach"),
                                               ("colour", "red", "model.parameters")])
def test_wing_parameters_checked_as_model_export_does(tmp_path, param, value, key):
    data = yaml.safe_load(yaml.safe_dump(GOLAND))
    data["model"]["parameters"][param] = value
    cfg = str(_cfg(tmp_path, data))
    flut = runner.invoke(app, ["flutter", cfg, "--out", str(tmp_path / "f")])
    export = runner.invoke(app, ["model", "export", cfg, "--out", str(tmp_path / "e")])
    assert _one_error_line(flut, key) == _one_error_line(export, key)     # the same check
    assert not (tmp_path / "f").exists()


def test_dask_backend_on_wing_flutter_is_refused(tmp_path):
    res = runner.invoke(app, ["flutter", str(CONFIGS / "goland.yaml"), "--out", str(tmp_path / "o"),
                              "--backend", "dask", "--scheduler", "tcp://127.0.0.1:8786"])
    assert "wing flutter search runs in this process" in _one_error_line(res, "--backend")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("jobs", ["0", "-3"])
def test_lyapunov_jobs_below_one(tmp_path, jobs):
    res = runner.invoke(app, ["lyapunov", str(_cfg(tmp_path, SCALAR)), "--jobs", jobs])
    _one_error_line(res, "--jobs")


def test_jobs_below_one_refused_by_the_python_api_too():
    from ocmsweep.workflows import lyapunov
    with pytest.raises(ConfigError, match="--jobs"):
        lyapunov(config=CONFIGS / "scalar.yaml", jobs=0)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ConfigError):
            Backend("loky", jobs=bad)


def test_workers_never_exceed_chunks_or_cpus(monkeypatch):
    from joblib import cpu_count
    assert n_workers(Backend("loky", jobs=64), 3) == min(3, cpu_count())
    assert n_workers(Backend("loky", jobs=64), 1) == 1
    assert n_workers(Backend("loky", jobs=1), 50) == 1
    started = []
    real = engine.Parallel

    def spy(n_jobs=None, **kw):
        started.append(n_jobs)
        return real(n_jobs=n_jobs, **kw)

    monkeypatch.setattr(engine, "Parallel", spy)
    out = run_chunks(_square, None, list(range(6)), backend=Backend("loky", jobs=64), chunk_size=3)
    assert out == [i * i for i in range(6)]
    assert started == ([min(2, cpu_count())] if cpu_count() > 1 else [])    # 2 chunks
    started.clear()
    run_chunks(_square, None, [1, 2], backend=Backend("loky", jobs=64), chunk_size=5)
    assert started == []                                   # one chunk: no pool at all


def _square(task, x):
    return x * x


# ---- misspelt keys: did you mean (issue 22) ------------------------------------------------

@pytest.mark.parametrize("edit, line", [
    (lambda d: d.update(plant={"perturbaton": {"delta_A": 0.1}}),
     "error: plant.perturbaton: unknown key (did you mean 'perturbation'?)"),
    (lambda d: d.update(perturbation={"delta_A": 0.1}),
     "error: perturbation: unknown key (did you mean 'plant.perturbation'?)"),
    # `num` cut short: the unknown `n` is named, not only "num: Field required"
    (lambda d: d["sweep"].update(nu_x={"log": [0.1, 10.0], "n": 5}),
     "error: sweep.nu_x.n: unknown key (did you mean 'num'?)"),
    (lambda d: d.update(design={"lqr": {"q": 2.0}}),
     "error: design.lqr.q: unknown key (did you mean 'Q'?)"),
    (lambda d: d.update(design={"lqr": {"Q": "idenity"}}),
     "error: design.lqr.Q: unknown matrix shorthand 'idenity' (did you mean 'identity'?); "
     "use 'identity', a number, {diag: [...]} or a nested list"),
    (lambda d: d.update(design={"kalman": {"R": "eye2"}}),
     "error: design.kalman.R: unknown matrix shorthand 'eye2'; use 'identity', a number, "
     "{diag: [...]} or a nested list"),
])
def test_misspelt_keys_did_you_mean(tmp_path, edit, line):
    data = yaml.safe_load(yaml.safe_dump(SCALAR))
    edit(data)
    for cmd in (["region"], ["lyapunov"], ["delay-margin"]):
        res = runner.invoke(app, [*cmd, str(_cfg(tmp_path, data)), "--out", str(tmp_path / "o")])
        assert res.exit_code == 2, res.output
        assert res.stderr == line + "\n"
        assert res.stdout == "" and not (tmp_path / "o").exists()


def test_identity_words_are_the_documented_set():
    """``identity``, ``eye``, ``I`` (any case) mean the identity (docs/guide.md); they are
    accepted at parse time, everything else refused there, before anything runs."""
    from ocmsweep.config.spec import IDENTITY_WORDS, parse_config, resolve_matrix
    import numpy as np
    for word in ("identity", "Identity", "eye", "EYE", "I", "i"):
        cfg = parse_config({**SCALAR, "design": {"lqr": {"Q": word}}})
        np.testing.assert_array_equal(resolve_matrix(cfg.design.lqr.Q, (2, 2), "k"), np.eye(2))
    assert IDENTITY_WORDS == ("identity", "eye", "i")


def test_subprocess_did_you_mean_and_renamed_section(tmp_path):
    """The console script: a misspelt key and the old resource section, one line each."""
    for extra, line in (({"plant": {"perturbaton": {"delta_A": 0.1}}},
                         "error: plant.perturbaton: unknown key (did you mean 'perturbation'?)\n"),
                        ({"limits": {"max_grid_points": 10}},
                         "error: limits: renamed to 'resources' (the resource limits: "
                         "max_memory_bytes, max_simulation_steps, ...); 'limits' is only a "
                         "simulation run's input limits\n")):
        proc = _ocmsweep("region", str(_cfg(tmp_path, {**SCALAR, **extra})), "--out",
                         str(tmp_path / "o"), cwd=tmp_path)
        assert (proc.returncode, proc.stdout, proc.stderr) == (2, "", line)
        assert not (tmp_path / "o").exists()
