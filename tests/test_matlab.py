"""MATLAB export: result files and designs to ``.mat``, read back and compared."""

import h5py
import numpy as np
import pytest
import scipy.io
import scipy.linalg as sla
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.io.matlab import DESIGN_VARIABLES, export_result_mat, mat_name

runner = CliRunner()

# Eq. (29) two-state system, configs/two_state.yaml (Q = R = I everywhere, no LTR).
A = np.array([[1.0, 2.0], [1.0, 0.5]])
B = np.array([[1.0], [0.0]])
C = np.array([[0.0, 1.0]])


def _reference_design():
    """The design computed here from textbook formulas with scipy (independent of ocmsweep)."""
    X = sla.solve_continuous_are(A, B, np.eye(2), np.eye(1))
    K = -B.T @ X                     # LQR, R = I; paper's sign: u = K_lqr x (Eq. 3), K = -R^-1 B^T P
    Y = sla.solve_continuous_are(A.T, C.T, np.eye(2), np.eye(1))
    L = Y @ C.T                                               # Kalman gain, R = I
    A_ref = A + B @ K                                         # Eq. (4)
    P = sla.solve_continuous_lyapunov(A_ref.T, -np.eye(2))    # A_ref^T P + P A_ref = -I
    K_unit = -np.linalg.solve(B.T @ np.linalg.inv(A_ref).T @ P @ B, B.T @ P)   # Eq. (16), G_x = I
    return {"design_K_lqr": K, "design_L": L, "design_A_ref": A_ref, "design_P": P,
            "design_K_ad_inf_unit": K_unit}


def test_model_export_carries_the_design(tmp_path):
    res = runner.invoke(app, ["model", "export", str(CONFIGS / "two_state.yaml"), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    mat = scipy.io.loadmat(tmp_path / "two_state_models.mat")
    for key, ref in _reference_design().items():
        np.testing.assert_allclose(mat[key], ref, rtol=1e-9, atol=1e-12, err_msg=key)
    np.testing.assert_allclose(mat["model_A"], A)
    assert np.isnan(mat["design_rho"]).all()                         # rho: null (no LTR)
    A0, A1 = mat["design_A_0"], mat["design_A_1"]
    assert A0.shape == (6, 6) and np.linalg.matrix_rank(A1) == 1     # rank m = 1 (core/ocm.py)
    # Neutral stability at nu_x = nu_y = 1.17674 (paper: 1.175; exact, tests/test_stability.py):
    # the spectral abscissa of A_0 + s A_1 changes sign at s = 2 / 1.17674 (stable for larger s,
    # i.e. smaller nu).
    alpha = lambda s: np.linalg.eigvals(A0 + s * A1).real.max()   # noqa: E731
    s_c = 2 / 1.176743379
    assert alpha(1.01 * s_c) < 0 < alpha(0.99 * s_c)


def test_export_config_and_no_design(tmp_path):
    res = runner.invoke(app, ["export", str(CONFIGS / "two_state.yaml"), "--out", str(tmp_path / "d.mat")])
    assert res.exit_code == 0, res.output
    assert set(DESIGN_VARIABLES) <= set(scipy.io.loadmat(tmp_path / "d.mat"))
    res = runner.invoke(app, ["model", "export", str(CONFIGS / "two_state.yaml"), "--no-design",
                              "--format", "npz", "--out", str(tmp_path)])
    assert res.exit_code == 0
    assert not any(k.startswith("design_") for k in np.load(tmp_path / "two_state_models.npz"))


def test_export_region_result(tmp_path):
    res = runner.invoke(app, ["region", str(CONFIGS / "two_state_perturbations.yaml"), "--out",
                              str(tmp_path), "--no-plot", "--json"])
    assert res.exit_code == 0
    h5 = tmp_path / "two_state_perturbations.h5"
    res = runner.invoke(app, ["export-mat", str(h5)])
    assert res.exit_code == 0, res.output
    assert res.stdout.strip() == f"wrote {tmp_path / 'two_state_perturbations.mat'}"
    mat = scipy.io.loadmat(tmp_path / "two_state_perturbations.mat", squeeze_me=True,
                           struct_as_record=False)
    with h5py.File(h5) as f:
        names = []
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
        for n in names:
            var = mat_name(n.replace("/", "_"))
            ref = f[n][()]
            if ref.dtype.kind in "fiu":
                np.testing.assert_array_equal(np.asarray(mat[var]).reshape(ref.shape), ref, err_msg=n)
        sa = f["spectral_abscissa"]
        meta = getattr(mat["meta"], "spectral_abscissa")
        assert meta.units == sa.attrs["units"]
        assert meta.dims == ",".join(d[0].name.lstrip("/") for d in sa.dims)
        assert mat["attrs"].config_yaml == f.attrs["config_yaml"]


def test_export_simulation_result(tmp_path):
    import textwrap
    cfg = tmp_path / "c.yaml"
    cfg.write_text(textwrap.dedent("""
        name: s
        model: {A: [[1.0]], B: [[-3.0]], C: [[1.0]]}
        simulation:
          defaults: {gamma_x: 1.0e6, gamma_y: 1.0e6, x0: [1.0], t_final: 0.5}
          cases:
            - {name: ocm_nu_1.0, nu: 1.0}
        """))
    assert runner.invoke(app, ["simulate", str(cfg), "--out", str(tmp_path), "--no-plot"]).exit_code == 0
    res = runner.invoke(app, ["export", str(tmp_path / "s_sim.h5"), "--out", str(tmp_path / "m")])
    assert res.exit_code == 0, res.output
    mat = scipy.io.loadmat(tmp_path / "m" / "s_sim.mat")
    with h5py.File(tmp_path / "s_sim.h5") as f:
        np.testing.assert_array_equal(mat["cases_ocm_nu_1_0_x"].reshape(f["cases/ocm_nu_1.0/x"].shape),
                                      f["cases/ocm_nu_1.0/x"][()])


def test_export_refuses_non_hdf5(tmp_path):
    bad = tmp_path / "x.h5"
    bad.write_bytes(b"not hdf5")
    res = runner.invoke(app, ["export", str(bad)])
    assert res.exit_code == 2 and res.stderr.startswith("error: RESULT: cannot read")
    assert not (tmp_path / "x.mat").exists()
    with pytest.raises(Exception):
        export_result_mat(bad, tmp_path / "y.mat")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.h5"]


def test_model_export_without_a_design(tmp_path):
    """The Goland wing model has no control input: no OCM design exists (B_c has no columns)."""
    res = runner.invoke(app, ["model", "export", str(CONFIGS / "goland.yaml"), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert res.stderr.startswith("note: no design written (model.B:")
    assert not any(k.startswith("design_") for k in scipy.io.loadmat(tmp_path / "goland_models.mat"))
    res = runner.invoke(app, ["model", "export", str(CONFIGS / "goland.yaml"), "--design",
                              "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and res.stderr.startswith("error: model.B:")
    assert not (tmp_path / "x" / "goland_models.mat").exists()


def test_model_export_returns_what_it_wrote(tmp_path):
    """``ocm.model_export`` returns a ``ModelExport``: the file (also usable as a path), its
    variables as the file's own index lists them, the models with their signal names, and the
    same variables again through ``save``/``to_mat``; the design is the textbook one."""
    import control as ct
    import ocmsweep as ocm
    from ocmsweep.errors import ConfigError
    g = ct.ss(A, B, C, 0, inputs=["aileron"], outputs=["roll"], states=["p", "phi"])
    e = ocm.model_export(g, perturbation={"delta_A": 0.05}, fmt="npz", out_dir=tmp_path)
    assert isinstance(e, ocm.ModelExport) and e.path == tmp_path / "model_models.npz"
    z = np.load(e)                                                   # os.PathLike
    assert sorted(z.files) == list(e.variables)
    np.testing.assert_array_equal(z["plant_A"], 1.05 * A)           # (1 + delta_A) A_c
    np.testing.assert_allclose(e.design["design_K_lqr"], _reference_design()["design_K_lqr"],
                               rtol=1e-9)
    s = e.summary()
    assert s["format"] == "npz" and s["design"] and s["note"] is None
    assert s["plant"]["input_names"] == ["aileron"] and s["model"]["state_names"] == ["p", "phi"]
    assert (s["plant"]["n_states"], s["plant"]["n_inputs"], s["plant"]["n_outputs"]) == (2, 1, 1)
    text = repr(e)
    assert text.startswith("ModelExport 'model'") and len(text.splitlines()) <= 15
    assert "aileron" in text and "<li>" in e._repr_html_()
    m = scipy.io.loadmat(e.to_mat(tmp_path / "copy.mat"))
    np.testing.assert_array_equal(m["plant_A"], z["plant_A"])
    assert {k for k in m if not k.startswith("__")} == set(z.files)
    with pytest.raises(ConfigError, match="suffix"):
        e.save(tmp_path / "copy.txt")
    bare = ocm.model_export(g, fmt="mat", out_dir=tmp_path / "m")
    assert bare.path.suffix == ".mat" and "design_K_lqr" in bare.variables
