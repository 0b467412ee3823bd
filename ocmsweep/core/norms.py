"""Shifted H2 norm ``||G||_σ-2`` of a model mismatch ``G_p(s) - G_c(s)`` (Eq. 30).

The plant and the controller's model may be unstable, so the paper measures their
difference with the H2 norm of the transfer matrix shifted right by ``σ`` (Eq. 30):

    ||G(s)||_σ-2 = ||G(s + σ)||_2 = ||C [(s + σ) I - A]^-1 B + D||_2,

with ``σ`` greater than the largest real part of every eigenvalue of ``A``.  Since
``G(s + σ) = C [s I - (A - σ I)]^-1 B + D``, this is the ordinary H2 norm of the
realization ``(A - σ I, B, C, D)``, which is Hurwitz once ``σ`` exceeds the spectral
abscissa.  For the difference ``G_p - G_c`` the shift must clear the eigenvalues of both
``A_p`` and ``A_c`` (the models may have different state counts, ``n_c ≤ n_p``).

Computation (controllability Gramian, one Lyapunov equation):

    A_σ X + X A_σ^T + B B^T = 0,    ||G||_σ-2^2 = trace(C X C^T)   (D = 0).

A nonzero feed-through difference ``D_p - D_c`` makes the H2 norm infinite; the result
is then ``inf`` with ``finite=False`` (never NaN).

Choice of σ
-----------
The value of the norm depends on ``σ`` (for ``1/(s + a)`` it is ``1/sqrt(2 (a + σ))``) and
grows without bound as ``σ`` approaches an unstable eigenvalue from above.  "Just above the
eigenvalues" with an infinitesimal margin would therefore give a number that is neither
reproducible nor comparable between models.  The default is

    σ = max(0, α) + margin,   α = max Re λ(A_p) ∪ λ(A_c),   margin = 1 (1/s),

a fixed absolute margin recorded in the result.  Numbers from a sweep are comparable only
at a common ``σ``: when the plant's eigenvalues change along a sweep (e.g. ``δ_A``), compute
one ``σ`` for the whole sweep with :func:`default_sigma` and pass it explicitly.  In the
``δ_B`` sweep of Fig. 7 ``A_p = A_c`` throughout, so the default ``σ`` is constant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import DesignError
from ..models.linear_model import LinearModel

__all__ = [
    "SigmaH2Norm",
    "DEFAULT_SIGMA_MARGIN",
    "spectral_abscissa_of_models",
    "default_sigma",
    "difference_model",
    "sigma_h2_norm",
    "mismatch_norm",
]

DEFAULT_SIGMA_MARGIN = 1.0
"""Default absolute margin (1/s) of σ above ``max(0, α)``; see the module docstring."""


@dataclass(frozen=True)
class SigmaH2Norm:
    """Result of an H_σ-2 norm evaluation (Eq. 30).

    Attributes
    ----------
    value : float
        ``||G(s + σ)||_2`` (same units as the model's output per unit input, times
        ``s^-1/2``); ``inf`` when the feed-through is nonzero.
    sigma : float
        Shift used (1/s).
    finite : bool
        False when the norm is infinite (nonzero feed-through ``D``).
    abscissa : float
        Largest real part of the eigenvalues the shift had to clear (1/s).
    sigma_auto : bool
        True when ``sigma`` was chosen automatically (``max(0, abscissa) + margin``).
    """

    value: float
    sigma: float
    finite: bool
    abscissa: float
    sigma_auto: bool


def spectral_abscissa_of_models(*models: LinearModel) -> float:
    """Largest real part of all eigenvalues of the ``A`` matrices of ``models`` (1/s).

    This is the ``α`` that the shift ``σ`` of Eq. (30) must exceed (see
    :func:`default_sigma`).

    Parameters
    ----------
    *models : LinearModel
        One or more state-space models (e.g. the plant and the controller's model, or all
        plants of a sweep); their state counts may differ.

    Returns
    -------
    float
        ``max Re λ(A)`` over all the models [1/s]; > 0 when any model is unstable.

    Raises
    ------
    DesignError
        When no model is given.

    Examples
    --------
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> stable = LinearModel.from_matrices([[-1.0]], [[1.0]], [[1.0]])
    >>> toy = LinearModel.from_matrices([[1, 2], [1, 0.5]], [[1], [0]], [[0, 1]])  # Eq. (29)
    >>> spectral_abscissa_of_models(stable)
    -1.0
    >>> round(spectral_abscissa_of_models(stable, toy), 4)      # (1.5 + sqrt(8.25)) / 2
    2.1861
    """
    if not models:
        raise DesignError("at least one model is needed")
    return float(max(np.linalg.eigvals(m.A).real.max() for m in models))


def default_sigma(*models: LinearModel, margin: float = DEFAULT_SIGMA_MARGIN) -> float:
    """Automatic shift ``σ = max(0, α) + margin`` for the given models (Eq. 30).

    Parameters
    ----------
    *models : LinearModel
        Every model whose eigenvalues the shift must clear (for a sweep: all plants and
        the controller's model, so that one ``σ`` serves the whole sweep).
    margin : float
        Absolute margin above ``max(0, α)`` in 1/s; must be > 0 and finite.

    Raises
    ------
    DesignError
        When ``margin`` is not a positive finite number.
    """
    return max(0.0, spectral_abscissa_of_models(*models)) + _check_margin(margin)


def difference_model(plant: LinearModel, model: LinearModel) -> LinearModel:
    """A realization of ``G_p(s) - G_c(s)`` with ``n_p + n_c`` states.

    With equal state counts the realization uses the error coordinates
    ``w = x_p - x_c`` (a similarity transform of the block-diagonal form):

        A = [[A_p, 0], [ΔA, A_c]],  B = [B_p; ΔB],  C = [ΔC, C_c],  D = ΔD,

    so identical models give exactly ``B = [B_p; 0]``, ``C = [0, C_c]`` and a zero norm
    without cancellation.  Otherwise (``n_c ≠ n_p``) it is the block-diagonal form
    ``A = diag(A_p, A_c)``, ``B = [B_p; B_c]``, ``C = [C_p, -C_c]``, ``D = D_p - D_c``.

    Parameters
    ----------
    plant : LinearModel
        True plant ``(A_p, B_p, C_p, D_p)`` (Eq. 1), ``n_p`` states.
    model : LinearModel
        Controller's model ``(A_c, B_c, C_c, D_c)``, ``n_c`` states; same number of inputs
        and outputs as ``plant``.

    Returns
    -------
    LinearModel
        ``(A, B, C, D)`` with ``n_p + n_c`` states, input ``u`` and output ``y_p - y_c``
        (the model whose shifted H2 norm is ``||G_p - G_c||_σ-2`` of Eq. 30, as in
        :func:`mismatch_norm`).

    Raises
    ------
    DesignError
        When the two models do not have the same inputs and outputs.

    Examples
    --------
    >>> from ocmsweep.models.linear_model import LinearModel
    >>> plant = LinearModel.from_matrices([[-1.0]], [[2.0]], [[1.0]])   # 2/(s + 1)
    >>> model = LinearModel.from_matrices([[-1.0]], [[1.0]], [[1.0]])   # 1/(s + 1)
    >>> diff = difference_model(plant, model)                          # 1/(s + 1)
    >>> diff.B, diff.C
    (array([[2.],
           [1.]]), array([[0., 1.]]))
    >>> round(mismatch_norm(plant, model).value, 12)   # 1/sqrt(2 (1 + σ)), σ = 1
    0.5
    """
    _check_io(plant, model)
    n_p, n_c = plant.n_states, model.n_states
    dD = plant.D - model.D
    if n_p == n_c:
        A = np.block([[plant.A, np.zeros((n_p, n_c))], [plant.A - model.A, model.A]])
        B = np.vstack([plant.B, plant.B - model.B])
        C = np.hstack([plant.C - model.C, model.C])
    else:
        A = sla.block_diag(plant.A, model.A)
        B = np.vstack([plant.B, model.B])
        C = np.hstack([plant.C, -model.C])
    return LinearModel(A, B, C, dD)


def sigma_h2_norm(G: LinearModel, *, sigma: float | None = None,
                  margin: float = DEFAULT_SIGMA_MARGIN) -> SigmaH2Norm:
    """H_σ-2 norm ``||G(s + σ)||_2`` of one (possibly unstable) model (Eq. 30).

    Parameters
    ----------
    G : LinearModel
        State-space model ``(A, B, C, D)``.
    sigma : float, optional
        Shift in 1/s; must be ≥ 0 and strictly above every real part of ``eig(A)``.
        Default ``max(0, α) + margin`` (:func:`default_sigma`).
    margin : float
        Margin (1/s) of the automatic shift; ignored when ``sigma`` is given.

    Returns
    -------
    SigmaH2Norm

    Raises
    ------
    DesignError
        When a given ``sigma`` is negative, not finite, or not above the eigenvalues.
    """
    return _shifted_h2(G, _spectral_abscissa(G.A), sigma, margin)


def mismatch_norm(plant: LinearModel, model: LinearModel, *, sigma: float | None = None,
                  margin: float = DEFAULT_SIGMA_MARGIN) -> SigmaH2Norm:
    """``||G_p(s) - G_c(s)||_σ-2`` between the true plant and the controller's model (Eq. 30).

    Parameters
    ----------
    plant : LinearModel
        True plant ``(A_p, B_p, C_p, D_p)``, ``n_p`` states.
    model : LinearModel
        Controller's model ``(A_c, B_c, C_c, D_c)``, ``n_c ≤ n_p`` states (any ``n_c`` is
        accepted); same inputs and outputs as the plant.
    sigma : float, optional
        Shift in 1/s; default ``max(0, α) + margin`` with ``α`` the largest real part of the
        eigenvalues of both ``A_p`` and ``A_c``.  Pass one value for a whole sweep.
    margin : float
        Margin (1/s) of the automatic shift.

    Returns
    -------
    SigmaH2Norm
        ``value = inf``, ``finite = False`` when ``D_p ≠ D_c`` (exact comparison).

    Raises
    ------
    DesignError
        On mismatched inputs/outputs, or a given ``sigma`` not above the eigenvalues.
    """
    diff = difference_model(plant, model)
    alpha = max(_spectral_abscissa(plant.A), _spectral_abscissa(model.A))
    return _shifted_h2(diff, alpha, sigma, margin)


def _shifted_h2(G: LinearModel, alpha: float, sigma, margin) -> SigmaH2Norm:
    auto = sigma is None
    if auto:
        sigma = max(0.0, alpha) + _check_margin(margin)
    else:
        sigma = float(sigma)
        if not np.isfinite(sigma) or sigma < 0:
            raise DesignError(f"sigma must be a finite number ≥ 0, got {sigma}", key="norm.sigma")
        if not sigma > alpha:
            raise DesignError(f"sigma = {sigma:.6g} is not above the largest real part of the "
                              f"eigenvalues ({alpha:.6g}); the shifted system (Eq. 30) is not "
                              "stable", key="norm.sigma")
    if np.any(G.D != 0):
        return SigmaH2Norm(value=float("inf"), sigma=sigma, finite=False, abscissa=alpha,
                           sigma_auto=auto)
    A_s = G.A - sigma * np.eye(G.n_states)
    X = sla.solve_continuous_lyapunov(A_s, -G.B @ G.B.T)
    sq = float(np.trace(G.C @ X @ G.C.T))
    if not np.isfinite(sq):
        raise DesignError("the Gramian of the shifted system is not finite; sigma is too close "
                          "to an eigenvalue", key="norm.sigma")
    return SigmaH2Norm(value=float(np.sqrt(max(sq, 0.0))), sigma=sigma, finite=True,
                       abscissa=alpha, sigma_auto=auto)


def _spectral_abscissa(A) -> float:
    return float(np.linalg.eigvals(A).real.max())


def _check_margin(margin) -> float:
    if not (np.isfinite(margin) and margin > 0):
        raise DesignError(f"sigma margin must be a positive finite number, got {margin}",
                          key="norm.sigma_margin")
    return float(margin)


def _check_io(plant: LinearModel, model: LinearModel) -> None:
    if plant.n_inputs != model.n_inputs or plant.n_outputs != model.n_outputs:
        raise DesignError(
            f"plant has {plant.n_inputs} inputs/{plant.n_outputs} outputs, the model "
            f"{model.n_inputs}/{model.n_outputs}; they must match", key="plant")
