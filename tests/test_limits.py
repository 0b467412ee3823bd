"""Sizes are bounded before anything is allocated or computed.

Each hostile input (an alias bomb, ``num: 1e8`` on both ν axes, ``t_final: 1e12``,
``t_final: 1e5``, ``dt: 1e-12``, ``tau: 1e6``, ``--gamma-scale 1e300``, a transient axis with
``num: 1e9``, an HDF5 model file declaring a 1e5 x 1e5 dataset) must end in exit 2 and one
``error: <key>: ...`` line naming the estimate and the limit, quickly and without writing
anything.  The step estimate is cross-checked against the integrator itself.
"""

import copy
import time

import h5py
import numpy as np
import pytest
import scipy.io
import yaml
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.config.limits import Resources, format_bytes, parse_bytes, simulation_estimate
from ocmsweep.config.spec import load_config, parse_config
from ocmsweep.errors import ConfigError
from ocmsweep.models.files import load_model
from ocmsweep.sweeps.budget import check_run
from ocmsweep.core.simulate import simulate
from ocmsweep.sweeps.simulation import resolve_cases

runner = CliRunner()


def _yaml(name):
    return yaml.safe_load((CONFIGS / name).read_text())


def _one_line_error(res, key, *words):
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"error: {key}: "), lines[0]
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# ---- (a) the YAML itself --------------------------------------------------------------------


def _bomb(levels=9):
    """The classic "billion laughs": 9 levels of 9 aliases, 9^9 ≈ 3.9e8 strings, < 1 KB."""
    text = 'name: bomb\nmodel:\n  builtin: gtm_like\n  parameters:\n    l0: &l0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    for i in range(1, levels):
        text += f"    l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]\n"
    return text + "flutter: {altitude_ft: [20000], mach: {linear: [0.5, 0.9], num: 3}}\n"


def test_alias_bomb_is_refused_before_it_expands(tmp_path):
    p = tmp_path / "bomb.yaml"
    p.write_text(_bomb())
    assert p.stat().st_size < 1500
    t0 = time.time()
    res = runner.invoke(app, ["flutter", str(p), "--out", str(tmp_path / "out")])
    _one_line_error(res, str(p), "expands to more than 1000000 nodes")
    assert time.time() - t0 < 20
    assert not (tmp_path / "out").exists()


def _tree_size(obj):
    """Independent count of the expanded tree: one per mapping, sequence, key and scalar."""
    if isinstance(obj, dict):
        return 1 + sum(_tree_size(k) + _tree_size(v) for k, v in obj.items())
    if isinstance(obj, list):
        return 1 + sum(_tree_size(v) for v in obj)
    return 1


def test_node_count_is_exact(tmp_path):
    """The bound counts aliases with multiplicity: loads at N nodes, refused at N - 1."""
    text = _bomb(levels=3).replace("flutter: {altitude_ft: [20000], mach: {linear: [0.5, 0.9], num: 3}}\n", "")
    p = tmp_path / "small.yaml"
    p.write_text(text)
    n = _tree_size(yaml.safe_load(text))
    assert n > 9 ** 3
    assert load_config(p, max_nodes=n).name == "bomb"
    with pytest.raises(ConfigError, match=f"more than {n - 1} nodes"):
        load_config(p, max_nodes=n - 1)


@pytest.mark.parametrize("content, words", [
    (b"name: x\nmodel: &m {builtin: wing, parameters: {p: *m}}\n", "recursive alias"),
    (b"\x89HDF\r\n\x1a\n\x00\x00\x00\x00", "not a UTF-8 text file (byte 0x89 at offset 0)"),
    ("name: caf\u00e9\n".encode("latin-1"), "not a UTF-8 text file (byte 0xe9 at offset 9)"),
    (b"name: x\x00\nmodel: {}\n", "NUL byte at offset 7"),
])
def test_hostile_config_files(tmp_path, content, words):
    p = tmp_path / "c.yaml"
    p.write_bytes(content)
    res = runner.invoke(app, ["region", str(p), "--out", str(tmp_path / "out")])
    _one_line_error(res, str(p), words)
    assert not (tmp_path / "out").exists()


# ---- (b) estimates of memory and work -------------------------------------------------------


def _cfg_file(tmp_path, data, name="c.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def test_oversize_grid_is_refused_and_the_limit_adjustable(tmp_path):
    data = _yaml("two_state.yaml")
    data["sweep"]["nu_x"]["num"] = data["sweep"]["nu_y"]["num"] = 1e8
    p = _cfg_file(tmp_path, data)
    t0 = time.time()
    res = runner.invoke(app, ["region", str(p), "--out", str(tmp_path / "out")])
    _one_line_error(res, "sweep.nu_x.num", "1e+16 grid points", "resources.max_grid_points (2e+08)")
    assert time.time() - t0 < 20
    assert not (tmp_path / "out").exists()
    data["resources"] = {"max_grid_points": 10 ** 17}          # raised: the memory bound is next
    res = runner.invoke(app, ["region", str(_cfg_file(tmp_path, data)), "--out", str(tmp_path / "out")])
    # 1e16 points x 8 B x 3 (per-scenario maps, stacked map, file buffer) = 2.4e17 B
    _one_line_error(res, "sweep.nu_x.num", "2.4e+17 B", "resources.max_memory_bytes (4 GiB)")
    res = runner.invoke(app, ["delay-margin", str(p), "--out", str(tmp_path / "out")])
    _one_line_error(res, "sweep.nu_x.num", "1e+08 grid points", "resources.max_memory_bytes")


def test_a_lowered_limit_refuses_a_shipped_config(tmp_path):
    data = _yaml("two_state.yaml")
    data["resources"] = {"max_grid_points": 40000, "max_memory_bytes": "1 GiB"}
    res = runner.invoke(app, ["region", str(_cfg_file(tmp_path, data)), "--out", str(tmp_path)])
    _one_line_error(res, "sweep.nu_x.num", "4.04e+04 grid points", "(4e+04)")   # 201 x 201
    assert parse_config(data).resources.max_memory_bytes == 2 ** 30
    bad = copy.deepcopy(data)
    bad["resources"] = {"max_memory_bytes": "lots"}
    with pytest.raises(ConfigError, match="resources.max_memory_bytes"):
        parse_config(bad)
    bad["resources"] = {"max_grid_point": 5}
    with pytest.raises(ConfigError, match="resources.max_grid_point: unknown key"):
        parse_config(bad)


def _sim_case(tmp_path, **defaults):
    data = _yaml("two_state_sim.yaml")
    data["simulation"].setdefault("defaults", {}).update(defaults)
    for c in data["simulation"]["cases"]:
        for k in defaults:
            c.pop(k, None)
    return _cfg_file(tmp_path, data)


@pytest.mark.parametrize("setting, extra, key, words", [
    ({"t_final": 1e12}, [], "simulation.cases.0.t_final", ["integration steps",
                                                         "resources.max_simulation_steps (1e+07)"]),
    ({"t_final": 1e5}, [], "simulation.cases.2.t_final", ["integration steps"]),
    ({"dt": 1e-12}, [], "simulation.cases.0.dt", ["step 5e-13 s at half the step",
                                                   "6e+13 integration steps"]),
    ({"tau": 1e6}, [], "simulation.cases.0.tau", ["delay buffer", "resources.max_delay_buffer"]),
    # cases 0-2 are baseline runs (Γ = 0): the first adaptive case, 3 (MRAC), is refused
    ({}, ["--gamma-scale", "1e300"], "simulation.cases.3.t_final", ["time scale",
                                                                  "integration steps"]),
])
def test_simulation_sizes_are_refused(tmp_path, setting, extra, key, words):
    p = _sim_case(tmp_path, **setting)
    t0 = time.time()
    res = runner.invoke(app, ["simulate", str(p), "--out", str(tmp_path / "out"), *extra])
    _one_line_error(res, key, *words)
    assert time.time() - t0 < 30
    assert not (tmp_path / "out").exists()


def test_the_half_step_check_is_in_the_budget(tmp_path):
    """A run that fits at its step but not at half of it (its convergence check) is refused
    unless the check is off: the limit is 1.5 t_final / dt steps."""
    cfg = load_config(_sim_case(tmp_path, dt=1e-3))
    run = resolve_cases(cfg)[0]
    n = round(float(run.kwargs["t_final"]) / 1e-3)                 # steps at dt
    limits = cfg.resources.model_copy(update={"max_simulation_steps": 3 * n // 2})
    assert check_run(run, limits)["n_steps"] <= limits.max_simulation_steps
    with pytest.raises(ConfigError, match="half the step") as err:
        check_run(run, limits, check=True)
    assert err.value.key == "simulation.cases.0.dt"


@pytest.mark.parametrize("change, key, words", [
    ({"nu": {"linear": [0.0, 1.0], "num": 1e9}}, "transient.nu.num",
     ["simulated grid points", "resources.max_simulations (1e+05)"]),
    ({"tau": [0.0, 1e6]}, "transient.run.tau", ["delay buffer"]),
])
def test_transient_sizes_are_refused(tmp_path, change, key, words):
    data = _yaml("two_state_transient.yaml")
    data["transient"].update(change)
    t0 = time.time()
    res = runner.invoke(app, ["transient", str(_cfg_file(tmp_path, data)), "--out",
                              str(tmp_path / "out")])
    _one_line_error(res, key, *words)
    assert time.time() - t0 < 30
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("tau, dt", [(0.0, None), (0.013, None), (0.0, 2e-3), (0.05, 3e-3)])
def test_step_estimate_matches_the_integrator(tau, dt):
    """The estimate's step and step count equal what simulate() then actually uses."""
    cfg = load_config(CONFIGS / "two_state_sim.yaml")
    run = resolve_cases(cfg, tau=tau)[0].with_(t_final=1.5, dt=dt)
    est = check_run(run, Resources())
    res = simulate(run.design, run.plant, **run.kwargs)
    assert res.n_steps == est["n_steps"]
    assert res.dt == pytest.approx(est["step"], rel=1e-12)
    assert est["n_delay"] == (round(tau / res.dt) if tau else 0)


def test_simulation_estimate_arithmetic():
    # 1e12 s at 1e-3 s: 1e15 steps; tau 0.01 s at dt 0.003 s: 4 steps of 0.0025 s
    assert simulation_estimate(t_final=1e12, step=1e-3)["n_steps"] == pytest.approx(1e15, rel=1e-9)
    e = simulation_estimate(t_final=1.0, step=0.003, tau=0.01, batch=3)
    assert e["n_delay"] == 4 and e["step"] == pytest.approx(0.0025) and e["n_steps"] == 400
    assert simulation_estimate(t_final=1.0, step=0.0)["n_steps"] == float("inf")
    assert parse_bytes("4GiB") == 4 * 2 ** 30 and parse_bytes("1.5 kB") == 1500
    assert format_bytes(2.4e17) == "213 PiB"


# ---- (c) model files ------------------------------------------------------------------------

A, B, C = np.array([[1.0, 2.0], [1.0, 0.5]]), np.array([[1.0], [0.0]]), np.array([[0.0, 1.0]])


def _h5_with_huge(path, huge_name):
    """A few-KB HDF5 file declaring a 1e5 x 1e5 float64 dataset (80 GB, never written)."""
    with h5py.File(path, "w") as f:
        f["A"], f["B"], f["C"] = A, B, C
        f.create_dataset(huge_name, shape=(100_000, 100_000), dtype="f8", chunks=(100, 100))


def test_unused_huge_dataset_is_never_read(tmp_path):
    p = tmp_path / "m.h5"
    _h5_with_huge(p, "unused")
    assert p.stat().st_size < 100_000
    t0 = time.time()
    (nm,) = load_model(p)
    assert time.time() - t0 < 5
    np.testing.assert_array_equal(nm.model.A, A)


def test_huge_declared_variable_is_refused(tmp_path):
    p = tmp_path / "m.h5"
    _h5_with_huge(p, "Abig")
    with pytest.raises(ConfigError, match=r"'Abig'.*declares shape \(100000, 100000\) \(8e\+10 bytes\)"):
        load_model(p, variables={"A": "Abig"})


@pytest.mark.parametrize("fmt", ["npz", "mat", "h5"])
def test_complex_matrices_are_refused(tmp_path, fmt):
    Ac = A + 1j * np.eye(2)
    p = tmp_path / f"m.{fmt}"
    if fmt == "npz":
        np.savez(p, A=Ac, B=B, C=C)
    elif fmt == "mat":
        scipy.io.savemat(p, {"A": Ac, "B": B, "C": C})
    else:
        with h5py.File(p, "w") as f:
            f["A"], f["B"], f["C"] = Ac, B, C
    with pytest.raises(ConfigError, match="complex; state-space matrices must be real"):
        load_model(p)


@pytest.mark.parametrize("damage", ["truncated", "garbage"])
def test_damaged_npz_is_one_line(tmp_path, damage):
    p = tmp_path / "m.npz"
    np.savez(p, A=A, B=B, C=C)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2] if damage == "truncated" else b"PK\x03\x04" + bytes(200))
    cfg = {"name": "m", "model": {"file": str(p)}}
    res = runner.invoke(app, ["region", str(_cfg_file(tmp_path, cfg)), "--out", str(tmp_path / "o")])
    _one_line_error(res, "model.file", "cannot read")


def test_the_resource_section_is_resources_and_old_limits_is_refused(tmp_path):
    """Issue 22: ``limits:`` meant resource limits, a run's input limits and a boolean; the
    resource section is ``resources:`` and an old top-level ``limits:`` says it was renamed
    (one line, exit 2, nothing written), while a run's ``limits:`` keeps its meaning."""
    data = _yaml("two_state.yaml")
    data["resources"] = {"max_grid_points": 40000}
    assert parse_config(data).resources.max_grid_points == 40000
    old = {k: v for k, v in data.items() if k != "resources"}
    old["limits"] = {"max_grid_points": 40000}
    res = runner.invoke(app, ["region", str(_cfg_file(tmp_path, old)), "--out",
                              str(tmp_path / "out")])
    assert res.exit_code == 2 and res.stdout == "" and not (tmp_path / "out").exists()
    assert res.stderr == ("error: limits: renamed to 'resources' (the resource limits: "
                          "max_memory_bytes, max_simulation_steps, ...); 'limits' is only a "
                          "simulation run's input limits\n")
    sim = _yaml("two_state_sim.yaml")
    sim["simulation"]["cases"][0]["limits"] = {"bound": 5.0}    # input limits, as before
    assert parse_config(sim).simulation.cases[0].limits.bound == 5.0
