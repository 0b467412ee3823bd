"""Exact stability boundaries in a plane of two perturbations (docs/tune.md).

Independent checks in the tests: the spectral abscissa at every curve point (LAPACK
eigenvalues), its sign on either side of the curve along the normal, and the stability of
a finer grid than the seeding one: every grid edge whose ends differ is crossed by a curve.
"""

import json

import h5py
import numpy as np
import pytest
from conftest import CONFIGS
from typer.testing import CliRunner

from ocmsweep.cli import app
from ocmsweep.config.spec import load_config, parse_config
from ocmsweep.core.delta_boundary import DeltaPlane, delta_plane_boundary
from ocmsweep.core.ocm import design_ocm
from ocmsweep.errors import ConfigError
from ocmsweep.models.linear_model import LinearModel
from ocmsweep.sweeps.delta_boundary import check_delta_boundary, run_delta_boundary
from ocmsweep.sweeps.region import run_region

RESIDUAL = 1e-9          # |max Re λ(A_cl∞)| [1/s] at a boundary point


def _design(m):
    n = m.n_states
    return design_ocm(m, Q_lqr=np.eye(n), R_lqr=np.eye(1), Q_est=np.eye(n), R_est=np.eye(1),
                      Q_lyap=np.eye(n))


def _segments_cross(curve, p, q):
    """Whether the polyline meets segment p-q (non-strict, so touching counts)."""
    a, b = curve[:-1], curve[1:]
    cr = lambda u, v: u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    d1, d2 = cr(q - p, a - p), cr(q - p, b - p)
    d3, d4 = cr(b - a, p - a), cr(b - a, q - a)
    return bool(np.any((d1 * d2 <= 0) & (d3 * d4 <= 0)))


def _distance(curve, x):
    a, b = curve[:-1], curve[1:]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", x - a, d) / np.maximum(np.einsum("ij,ij->i", d, d),
                                                              1e-300), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * d - x, axis=1)))


def _check(plane, curves, n_fine, chord_tol):
    lo, hi = np.array(plane.lower), np.array(plane.upper)
    for c in curves:
        assert max(abs(plane.abscissa(p)) for p in c) <= RESIDUAL
        for p in c[1:-1:3]:                        # the two sides of the curve differ
            a, g = plane.abscissa_gradient(p)
            n = g / np.linalg.norm(g) * 1e-6 * np.linalg.norm(hi - lo)
            assert plane.abscissa(p + n) > 0 > plane.abscissa(p - n)
    xa, xb = np.linspace(lo[0], hi[0], n_fine), np.linspace(lo[1], hi[1], n_fine)
    st = np.array([[plane.abscissa((x, y)) < 0 for y in xb] for x in xa])
    missed = 0
    for i in range(n_fine):
        for j in range(n_fine):
            for i2, j2 in ((i + 1, j), (i, j + 1)):
                if i2 >= n_fine or j2 >= n_fine or st[i, j] == st[i2, j2]:
                    continue
                p, q = np.array([xa[i], xb[j]]), np.array([xa[i2], xb[j2]])
                if not any(_segments_cross(c, p, q) for c in curves):
                    # only a grid point closer to the curve than the polyline's chord error
                    near = min(min(_distance(c, p), _distance(c, q)) for c in curves)
                    assert near <= chord_tol, (p, q, near)
                    missed += 1
    return st, missed


def test_two_state_plane_is_one_exact_curve():
    m = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])     # Eq. (29)
    base = {"delta_A": 0.0, "delta_B": 0.0, "delta_C": -0.05, "delta_D": 0.0}
    plane = DeltaPlane(_design(m), m, base, ("delta_A", "delta_B"), (0.0, -0.2), (0.2, 0.0), 2.0)
    a, b = np.linspace(0, 0.2, 6), np.linspace(-0.2, 0, 6)
    st = np.array([[plane.abscissa((x, y)) < 0 for y in b] for x in a])
    curves = delta_plane_boundary(plane, a, b, st)
    assert len(curves) == 1
    st_fine, missed = _check(plane, curves, 31, chord_tol=1e-4)
    assert missed == 0
    c = curves[0]
    # ends on the box: delta_A = 0 (at delta_B = -0.101) and delta_B = 0 (at delta_A = 0.112)
    assert c[0][0] == 0.0 and c[-1][1] == 0.0


def test_closed_curve_with_a_corner():
    """A 3-state loop whose stable island in (delta_A, delta_B) is bounded by one closed
    curve with a corner (two eigenvalues exchange the lead): found and closed."""
    m = LinearModel.from_matrices(
        [[0.283905, 0.294448, 0.962129], [0.928422, 1.332093, 0.806363],
         [-0.335608, -0.054269, 0.494215]], [[-0.310292], [0.549439], [1.153609]],
        [[-0.801246, -1.770384, 1.193655]])
    base = {"delta_A": 0.0, "delta_B": 0.0, "delta_C": 0.0, "delta_D": 0.0}
    plane = DeltaPlane(_design(m), m, base, ("delta_A", "delta_B"), (-0.9, -0.9), (1.5, 1.5), 1.0)
    a = b = np.linspace(-0.9, 1.5, 13)
    st = np.array([[plane.abscissa((x, y)) < 0 for y in b] for x in a])
    assert st.any() and not st.all()
    curves = delta_plane_boundary(plane, a, b, st)
    assert len(curves) == 1 and np.array_equal(curves[0][0], curves[0][-1])     # closed
    _check(plane, curves, 25, chord_tol=2e-3)


def _region_cfg(**db):
    return parse_config({"name": "dp",
        "model": {"A": [[1, 2], [1, 0.5]], "B": [[1], [0]], "C": [[0, 1]]},
        "plant": {"perturbation": {"delta_C": -0.05}},
        "sweep": {"diagonal": True, "nu_x": [1.0],
                  "delta_A": {"linear": [0, 0.2], "num": 5},
                  "delta_B": {"linear": [-0.2, 0], "num": 5}},
        "delta_boundary": db or {"nu": 1.0}})


def test_sweep_map_is_exact_and_agrees_with_the_curve():
    cfg = _region_cfg()
    db = run_delta_boundary(cfg, run_region(cfg, jobs=1))
    assert db.s == 2.0 and db.max_residual <= RESIDUAL and len(db.curves) == 1
    # the exact map (from the scenarios' s-intervals) equals LAPACK at every grid point
    from ocmsweep.sweeps.region import build_region_task
    from ocmsweep.sweeps.tune import task_design
    task, *_ = build_region_task(cfg)
    plane = DeltaPlane(task_design(task), task.plant_base, dict(task.perturbation),
                       ("delta_A", "delta_B"), (0.0, -0.2), (0.2, 0.0), 2.0)
    a, b = db.axes
    lapack = np.array([[plane.abscissa((x, y)) < 0 for y in b.values] for x in a.values])
    assert np.array_equal(db.stable, lapack)


def test_config_errors():
    with pytest.raises(ConfigError, match="delta_boundary: give nu"):
        _region_cfg(nu_y=1.0)
    one_axis = parse_config({"name": "x", "model": {"A": [[-1]], "B": [[1]], "C": [[1]]},
                             "sweep": {"delta_A": [0, 0.1]}, "delta_boundary": {"nu": 1.0}})
    with pytest.raises(ConfigError, match="needs exactly two delta_"):
        check_delta_boundary(one_axis)


def test_region_cli_writes_the_curves(tmp_path):
    res = CliRunner().invoke(app, ["region", str(CONFIGS / "two_state_delta_plane.yaml"),
                                   "--out", str(tmp_path), "--json", "--jobs", "1",
                                   "--no-progress", "--no-plot"])
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    import jsonschema
    from pathlib import Path
    schema = json.loads((Path(__file__).parent.parent / "docs/json/region.schema.json").read_text())
    jsonschema.validate(s, schema, cls=jsonschema.Draft202012Validator)
    (curve,) = s["delta_boundary"]
    assert curve[0][0] == 0.0 and curve[-1][1] == 0.0
    with h5py.File(tmp_path / "two_state_delta_plane.h5") as f:
        pts = f["delta_boundary_points"][()]
        assert pts.shape == (len(curve), 2)
        np.testing.assert_array_equal(pts, np.array(curve))
        assert f["delta_boundary_stable"].dims[0][0].name == "/delta_A"
        assert f.attrs["delta_boundary_max_residual"] <= RESIDUAL
    assert load_config(CONFIGS / "two_state_delta_plane.yaml").delta_boundary.nu == 1.0
