"""Tests of ocmsweep.core.kernels: the compiled step loop of the fixed-step engine.

Reference: the numpy implementation of the same engine in ``ocmsweep/core/fixed_step.py``
(selected by making :func:`kernel_supports` refuse), which the rest of the suite checks
against LSODA, the closed forms of the paper and the adaptive engine.  The kernel performs
the same operations in the same order per member, so the two agree to rounding: one
tolerance, 1e-12 relative on states and gains; verdicts, divergence times and step counts
exactly.
"""

import numpy as np
import pytest

from ocmsweep.core import kernels as KR
from ocmsweep.core.ocm import design_ocm
from ocmsweep.core.simulate import Command, InputLimits, eq33_limits, simulate
from ocmsweep.models.linear_model import LinearModel, perturb

I2, I1 = np.eye(2), np.eye(1)
MODEL = LinearModel.from_matrices([[1.0, 2.0], [1.0, 0.5]], [[1.0], [0.0]], [[0.0, 1.0]])  # Eq. 29
PLANT = perturb(MODEL, delta_A=0.05, delta_B=-0.05, delta_C=-0.05)                         # Fig. 5
DESIGN = design_ocm(MODEL, Q_lqr=I2, R_lqr=I1, Q_est=I2, R_est=I1, Q_lyap=I2)
SCALAR = LinearModel.from_matrices([[1.0]], [[-3.0]], [[1.0]])                             # Fig. 2
SCALAR_DESIGN = design_ocm(SCALAR, Q_lqr=I1, R_lqr=I1, Q_est=I1, R_est=I1, Q_lyap=I1)
RTOL = 1e-12
NU3 = np.array([0.1, 0.5, 1.5])

CASES = {
    "linear": dict(nu_x=NU3, t_final=3.0),
    "rk4": dict(nu_x=NU3, t_final=3.0, method="rk4"),
    "delay": dict(nu_x=NU3, t_final=3.0, delay=0.005),
    "bounds": dict(nu_x=NU3, t_final=3.0, limits=InputLimits.build(1, bound=2.0)),
    "bounds_observer_applied": dict(nu_x=NU3, t_final=3.0, observer_input="applied",
                                    limits=InputLimits.build(1, lower=-1.0, upper=3.0)),
    "bounds_and_delay": dict(nu_x=NU3, t_final=3.0, delay=0.01,
                             limits=InputLimits.build(1, bound=2.0)),
    "kx_only": dict(nu_x=NU3, t_final=3.0, adapt_y=False, delay=0.01),
    "diverging_member": dict(nu_x=np.array([0.01, 0.5]), t_final=3.0, delay=0.02,
                             divergence_threshold=1e3),
    "nu_zero": dict(nu_x=0.0, t_final=2.0),
    "gamma_scale_and_records": dict(nu_x=0.3, gamma_scale=np.array([0.1, 1.0, 3.0]),
                                    t_final=2.0, delay=0.003, record_every=7),
    "step_command": dict(nu_x=NU3, t_final=3.0, command=Command.step(1.0, MODEL.B, t_start=0.4)),
    "command_into_plant_and_law": dict(
        nu_x=NU3, t_final=3.0, limits=InputLimits.build(1, bound=5.0),
        command=Command.step(1.0, MODEL.B, t_start=0.0, B_plant=[[0.5], [0.0]],
                             B_obs=[[0.2], [0.1]], K_ff=[[-0.7]])),
    "doublet_with_delay": dict(nu_x=NU3, t_final=3.0, delay=0.01,
                               command=Command.doublet(0.5, 0.6, MODEL.B, t_start=0.3,
                                                       K_ff=[[0.3]])),
}


def _run(kernel, monkeypatch, design=DESIGN, plant=PLANT, x0=(10.0, -1.0), **kw):
    with monkeypatch.context() as mp:
        if not kernel:
            mp.setattr(KR, "kernel_supports", lambda **k: False)
        return simulate(design, plant, x0=list(x0), gamma_x=1e4, gamma_y=1e4, **kw)


def _close(a, b, rtol=RTOL):
    scale = max(np.nanmax(np.abs(b)), 1e-300)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    assert np.nanmax(np.abs(a - b)) <= rtol * scale


@pytest.mark.parametrize("case", list(CASES))
def test_kernel_matches_the_numpy_engine(case, monkeypatch):
    calls = []
    orig = KR.fixed_strang_steps
    monkeypatch.setattr(KR, "fixed_strang_steps", lambda **k: (calls.append(1), orig(**k))[1])
    kw = CASES[case]
    a = _run(True, monkeypatch, **kw)
    b = _run(False, monkeypatch, **kw)
    assert calls == [1]                                   # the kernel ran once, numpy once
    assert a.n_steps == b.n_steps and a.dt == b.dt
    np.testing.assert_array_equal(a.t, b.t)
    for name in ("x", "x_hat", "x_ref", "K_x", "K_y", "u", "u_applied"):
        _close(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.diverged, b.diverged)
    np.testing.assert_array_equal(a.diverged_time, b.diverged_time)
    _close(a.growth_rate, b.growth_rate)


def test_kernel_on_a_batch_of_plants_and_the_scalar_loop(monkeypatch):
    """Per-member plant matrices (a δB batch) and the scalar Fig. 2 loop with Γ = 1e6."""
    plants = [perturb(MODEL, delta_B=v) for v in (-0.3, 0.0, 0.3)]
    a = _run(True, monkeypatch, plant=plants, nu_x=0.5, t_final=2.0, delay=0.01)
    b = _run(False, monkeypatch, plant=plants, nu_x=0.5, t_final=2.0, delay=0.01)
    _close(a.x, b.x)
    _close(a.K_x, b.K_x)
    a = _run(True, monkeypatch, design=SCALAR_DESIGN, plant=SCALAR, x0=(1.0,), nu_x=1.0,
             t_final=3.0, delay=0.13)
    b = _run(False, monkeypatch, design=SCALAR_DESIGN, plant=SCALAR, x0=(1.0,), nu_x=1.0,
             t_final=3.0, delay=0.13)
    _close(a.x, b.x)
    _close(a.u, b.u)


# a 2-input, 2-output, 3-state model (M = B^T A_ref^-T P B is 2 x 2: the eigen-decomposition
# path of the exact gain flow)
MIMO = LinearModel.from_matrices([[0.5, 1.0, 0.0], [0.0, -1.0, 2.0], [1.0, 0.0, -2.0]],
                                 [[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]],
                                 [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
MIMO_PLANT = perturb(MIMO, delta_A=0.05, delta_B=-0.05)
MIMO_DESIGN = design_ocm(MIMO, Q_lqr=np.eye(3), R_lqr=I2, Q_est=np.eye(3), R_est=I2,
                         Q_lyap=np.eye(3))


@pytest.mark.parametrize("kw", [dict(), dict(delay=0.01), dict(method="rk4"),
                                dict(limits=InputLimits.build(2, lower=[-1.0, -2.0],
                                                              upper=[1.5, 2.0])),
                                dict(adapt_y=False, delay=0.004,
                                     limits=InputLimits.build(2, bound=1.0))],
                         ids=["linear", "delay", "rk4", "bounds", "kx_only_delay_bounds"])
def test_kernel_matches_the_numpy_engine_with_two_inputs(kw, monkeypatch):
    """Two inputs: ``M`` is 2 × 2, the gain flow goes through its eigen-decomposition (complex
    ``expm1`` in the kernel, numpy's in the reference)."""
    seen = []
    orig = KR.fixed_strang_steps
    monkeypatch.setattr(KR, "fixed_strang_steps",
                        lambda **k: (seen.append(k["use_mu"]), orig(**k))[1])
    a = _run(True, monkeypatch, design=MIMO_DESIGN, plant=MIMO_PLANT, x0=(1.0, -1.0, 0.5),
             nu_x=np.array([0.2, 2.0]), t_final=2.0, **kw)
    b = _run(False, monkeypatch, design=MIMO_DESIGN, plant=MIMO_PLANT, x0=(1.0, -1.0, 0.5),
             nu_x=np.array([0.2, 2.0]), t_final=2.0, **kw)
    assert seen == [False] and a.n_steps == b.n_steps
    for name in ("x", "x_hat", "K_x", "K_y", "u", "u_applied"):
        _close(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.diverged, b.diverged)


def test_kernel_supports():
    """What the kernel covers: every loop without direct feed-through."""
    assert KR.kernel_supports(has_D=False)
    assert not KR.kernel_supports(has_D=True)


def test_uncovered_loops_run_on_numpy(monkeypatch):
    """A loop with direct feed-through (an algebraic loop in ``u``) does not call the kernel
    (and still runs)."""
    calls = []
    monkeypatch.setattr(KR, "fixed_strang_steps", lambda **k: calls.append(1))
    mD = LinearModel.from_matrices(MODEL.A, MODEL.B, MODEL.C, [[0.1]])
    dD = design_ocm(mD, Q_lqr=I2, R_lqr=I1, Q_est=I2, R_est=I1, Q_lyap=I2)
    r = simulate(dD, mD, x0=[1.0, 0.0], gamma_x=1e2, gamma_y=1e2, nu_x=0.5, t_final=0.5)
    assert not calls and np.isfinite(r.x).all()


@pytest.mark.parametrize("mode", ["position", "difference"])
def test_kernel_matches_the_numpy_engine_with_relative_limits(mode, monkeypatch):
    """Per-channel bounds plus a relative chain between the two inputs (the Eq. (33) kind),
    with and without delay."""
    from ocmsweep.core.simulate import RelativeChain
    lim = InputLimits.build(2, bound=[2.0, 3.0], chains=[RelativeChain((0, 1), (0.02,), mode)])
    for extra in (dict(), dict(delay=0.01, observer_input="applied")):
        kw = dict(design=MIMO_DESIGN, plant=MIMO_PLANT, x0=(1.0, -1.0, 0.5),
                  nu_x=np.array([0.2, 2.0]), t_final=2.0, limits=lim, **extra)
        a = _run(True, monkeypatch, **kw)
        b = _run(False, monkeypatch, **kw)
        assert np.any(a.u_applied != a.u)                   # the limits act
        for name in ("x", "x_hat", "K_x", "K_y", "u", "u_applied"):
            _close(getattr(a, name), getattr(b, name))


@pytest.mark.parametrize("max_gap", [0, 3, 100])
def test_column_segments_reproduce_the_dense_product(max_gap):
    """The runs of ``column_segments`` multiply like the dense matrix (numpy's ``@`` as the
    reference), for sparse, empty-column and dense matrices, ``out =`` and ``out +=``."""
    rng = np.random.default_rng(4)
    # a state-space-like matrix: identity and lag diagonals beside a dense block
    blocks = np.zeros((31, 36))
    blocks[:10, 10:20] = np.eye(10)
    blocks[10:20, :20] = rng.standard_normal((10, 20))
    blocks[20:30, 20:30] = np.diag(rng.standard_normal(10)) + np.diag(rng.standard_normal(9), -1)
    blocks[5, 33] = 1.5
    blocks[30, 2:34] = rng.standard_normal(32) * (rng.random(32) < 0.6)   # a gain-like row
    cases = [rng.standard_normal(shape) * (rng.random(shape) < density)
             for shape, density in (((40, 30), 0.15), ((5, 7), 1.0), ((6, 4), 0.0),
                                    ((1, 9), 0.5))] + [blocks, blocks.T.copy()]
    for A in cases:
        shape = A.shape
        x = rng.standard_normal(shape[1])
        out = np.full(shape[0], np.nan)
        seg = KR.column_segments(A, max_gap=max_gap)
        assert seg[4].size + seg[9].size + seg[14].size >= np.count_nonzero(A)
        if A is blocks:     # the dense and gain-like rows are row spans, which leaves the
            assert seg[10].tolist() == list(range(10, 20)) + [30]    # identity and the two
            assert sorted(seg[7].tolist()) == [9, 10, 10]            # lags as diagonals
        KR.segment_matvec(seg, x, out, False)
        np.testing.assert_allclose(out, A @ x, rtol=1e-13, atol=1e-13)
        KR.segment_matvec(seg, x, out, True)
        np.testing.assert_allclose(out, 2 * (A @ x), rtol=1e-13, atol=1e-13)


def test_compiled_loop_is_found_in_the_cache_after_a_run(monkeypatch):
    """After a compiled run the on-disk cache holds the loop (``kernels_cached``), so a new
    process neither compiles again nor announces it; with no cached loop and nothing
    compiled in the process, one line says that compiling starts."""
    import logging
    from ocmsweep.core.jit import cache_dir
    _run(True, monkeypatch, nu_x=0.5, t_final=0.05)
    if cache_dir() is not None:
        assert KR.kernels_cached()
    records = []
    handler = logging.Handler()
    handler.emit = records.append
    log = logging.getLogger("ocmsweep")
    log.addHandler(handler)
    try:
        orig = KR._steps

        class Fresh:                             # a loop compiled in no process yet
            signatures = []

            def __call__(self, *a):
                return orig(*a)
        monkeypatch.setattr(KR, "_steps", Fresh())
        monkeypatch.setattr(KR, "kernels_cached", lambda: False)
        _run(True, monkeypatch, nu_x=0.5, t_final=0.05)
    finally:
        log.removeHandler(handler)
    assert len(records) == 1 and "compiling the simulation kernels" in records[0].getMessage()
