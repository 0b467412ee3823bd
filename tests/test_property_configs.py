"""Property: whatever a config holds, every command keeps the error contract.

hypothesis mutates the shipped configs — a value replaced by another type, a size, NaN/±inf,
unicode, an empty or nested container; a key deleted, added or renamed; a value nested one
level deeper; the YAML text itself cut, doubled or given foreign characters — and runs
each command on the result.  The contract (README "Limits and safety"): exit status 0, or
exit status 2 (3 for a diverged simulation) with exactly one line ``error: <key>: ...`` on
stderr and nothing on stdout; never an exception escaping to a traceback.

``flutter-suppression`` is left out: its gtm_like design alone takes ~40 s on this machine,
whatever the axes (its input checks are covered in tests/test_workflows_suppression.py).
Cost is bounded: the shipped configs' axes are first cut to a few points and their runs to
a short time, and every mutated config gets a tight ``limits:`` section (never mutated), so
an accepted mutation is a small run and a huge one is refused before it starts.  The
examples are derandomized (the suite is deterministic); ``HYPOTHESIS_PROFILE=thorough``
runs 20 times as many, randomized.
"""

from __future__ import annotations

import copy
import math
import os
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from ocmsweep.cli import app

ROOT = Path(__file__).resolve().parent.parent
runner = CliRunner()

settings.register_profile("suite", max_examples=12, deadline=None, derandomize=True,
                          database=None, suppress_health_check=list(HealthCheck))
settings.register_profile("thorough", max_examples=240, deadline=None,
                          suppress_health_check=list(HealthCheck))
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "suite"))

#: Resource limits every mutated config runs under (small enough for a fast suite).
TIGHT = {"max_memory_bytes": "64MiB", "max_grid_points": 2000, "max_scenarios": 8,
         "max_model_evaluations": 40, "max_simulation_steps": 20000,
         "max_delay_buffer": 20000, "max_simulations": 30}

#: command → (shipped config, extra options)
COMMANDS = {
    "region": ("two_state.yaml", ["--no-plot", "--jobs", "1"]),
    "delay-margin": ("scalar.yaml", ["--no-plot", "--jobs", "1"]),
    "lyapunov": ("two_state.yaml", ["--jobs", "1"]),
    "simulate": ("scalar_sim.yaml", ["--no-plot", "--jobs", "1"]),
    "verify": ("scalar_sim.yaml", ["--jobs", "1"]),
    "transient": ("two_state_transient.yaml", ["--no-plot", "--jobs", "1"]),
    "flutter": ("goland.yaml", ["--no-plot", "--jobs", "1"]),
    "export": ("scalar.yaml", []),
}


def _shrink(node):
    """Axes to <= 4 points, runs to <= 1 s: the unmutated config is a small run."""
    if isinstance(node, dict):
        out = {}
        for k, v in node.items():
            if k == "num" and isinstance(v, int):
                out[k] = min(v, 4)
            elif k == "t_final" and isinstance(v, (int, float)):
                out[k] = min(float(v), 1.0)
            elif k in ("nu_x", "nu_y", "nu", "tau", "gamma_scale", "mach", "altitude_ft",
                       "delta_A", "delta_B", "delta_C", "delta_D", "rho", "amplitudes",
                       "factors") and isinstance(v, list):
                out[k] = v[:3]
            elif k == "cases" and isinstance(v, list):
                out[k] = [_shrink(c) for c in v[:2]]
            else:
                out[k] = _shrink(v)
        return out
    if isinstance(node, list):
        return [_shrink(v) for v in node]
    return node


BASES = {cmd: _shrink(yaml.safe_load((ROOT / "configs" / cfg).read_text()))
         for cmd, (cfg, _) in COMMANDS.items()}


def _paths(node, prefix=()):
    """Every (path, value) of the config tree (dict keys and list indices)."""
    yield prefix, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node[:6]):
            yield from _paths(v, prefix + (i,))


def _get_parent(tree, path):
    node = tree
    for p in path[:-1]:
        node = node[p]
    return node


HOSTILE = st.one_of(
    st.sampled_from([None, True, False, "yes", "off", "", "identity", 0, -1, 1, 2 ** 63,
                     10 ** 30, 1e308, -1e-308, 1e-320, math.nan, math.inf, -math.inf,
                     [], {}, [[]], [[[1.0]]], {"log": [1e-3, 1e3], "num": 10 ** 9},
                     {"linear": [0, 1], "num": 0}, "../../etc/passwd", "a/b", ".hidden",
                     "n" * 300, [math.nan, 1.0], [1.0, "x"], {"diag": [1, -1]}]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10 ** 20, max_value=10 ** 20),
    st.text(st.characters(blacklist_categories=("Cs",)), max_size=40),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=5),
)


@st.composite
def mutated_config(draw, command):
    """(YAML text, what was done) for one mutated config of ``command``."""
    tree = copy.deepcopy(BASES[command])
    steps = []
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p, _ in _paths(tree) if p and p[0] != "limits"]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = _get_parent(tree, path)
        op = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add_key",
                                   "rename_key", "nest", "grow"]))
        last = path[-1]
        if op == "replace":
            parent[last] = copy.deepcopy(draw(HOSTILE))      # never mutate the strategy's own
        elif op == "delete" and isinstance(parent, dict):
            del parent[last]
        elif op == "delete":
            parent.pop(last)
        elif op == "add_key" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=12))] = copy.deepcopy(draw(HOSTILE))
        elif op == "rename_key" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=12))] = parent.pop(last)
        elif op == "nest":
            parent[last] = draw(st.sampled_from([[parent[last]], {"x": parent[last]},
                                                 [[parent[last]]]]))
        elif op == "grow" and isinstance(parent[last], list):
            parent[last] = parent[last] * draw(st.integers(2, 50))
        steps.append((op, path))
    tree["resources"] = dict(TIGHT)
    text = yaml.safe_dump(tree, allow_unicode=True, sort_keys=False)
    raw = draw(st.sampled_from(["none", "none", "none", "cut", "double", "insert"]))
    if raw == "cut":
        text = text[:draw(st.integers(0, len(text)))]
    elif raw == "double":
        lines = text.splitlines(keepends=True)
        i = draw(st.integers(0, max(0, len(lines) - 1)))
        text = "".join(lines[:i + 1] + lines[i:i + 1] + lines[i + 1:])
    elif raw == "insert":
        i = draw(st.integers(0, len(text)))
        text = text[:i] + draw(st.text(min_size=1, max_size=8)) + text[i:]
    return text, steps + [("text", raw)]


def _check_contract(command, res, what):
    assert res.exception is None or isinstance(res.exception, SystemExit), (
        what, "".join(__import__("traceback").format_exception(res.exception)))
    allowed = (0, 2, 3) if command in ("simulate", "verify") else (0, 2)
    assert res.exit_code in allowed, (what, res.exit_code, res.stdout, res.stderr)
    if res.exit_code != 0:
        assert res.stderr.count("\n") == 1 and res.stderr.startswith("error: "), (
            what, res.stderr)
        if res.exit_code == 2:
            assert res.stdout == "", (what, res.stdout)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_mutated_configs_keep_the_error_contract(command, tmp_path_factory):
    extra = COMMANDS[command][1]

    @given(case=mutated_config(command))
    def run(case):
        text, what = case
        d = tmp_path_factory.mktemp("prop")
        cfg = d / "c.yaml"
        cfg.write_text(text, encoding="utf-8", errors="surrogatepass")
        res = runner.invoke(app, [command, str(cfg), "--out", str(d / "o"), *extra])
        _check_contract(command, res, what)

    run()


def test_unmutated_bases_run(tmp_path):
    """The shrunk configs run under the tight limits: mutations start from a working run."""
    for command, (_, extra) in COMMANDS.items():
        cfg = tmp_path / f"{command}.yaml"
        cfg.write_text(yaml.safe_dump(dict(BASES[command], resources=TIGHT)))
        res = runner.invoke(app, [command, str(cfg), "--out", str(tmp_path / command), *extra])
        assert res.exit_code == 0, (command, res.stderr)
