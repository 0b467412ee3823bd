"""Input limits of the adaptive loop: per-channel bounds and relative chains (Eq. 33).

What reaches the plant is ``u_a = lim(u)``; the controller does not know the limits
(Section IV.A).  One implementation, used by every engine (:mod:`ocmsweep.core.loop`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DesignError

__all__ = ["RelativeChain", "InputLimits", "eq33_limits"]

@dataclass(frozen=True)
class RelativeChain:
    """A chain of neighbouring control surfaces with limited relative deflection.

    Attributes
    ----------
    channels : tuple of int
        Input indices ``(i_0, i_1, ..., i_k)`` in chain order.
    max_step : tuple of float
        ``k`` limits ``r_1..r_k`` (same units as ``u``, > 0), one per link.
    mode : {"position", "difference"}
        ``"position"``: the channels are absolute positions; walking the chain,
        ``δ_{i_0} = v_{i_0}`` and ``δ_{i_j} = δ_{i_{j-1}} + sat_{r_j}(v_{i_j} - δ_{i_{j-1}})``
        (``v`` the input after the per-channel bounds), so ``|δ_{i_j} - δ_{i_{j-1}}| ≤ r_j``.
        ``"difference"`` (Eq. 33 as printed): channel ``i_j, j ≥ 1`` *is* the difference
        from its neighbour, ``δ_{i_j} = sat_{r_j}(v_{i_j})``; the surface positions are the
        running sums (:meth:`InputLimits.positions`).
    """

    channels: tuple
    max_step: tuple
    mode: str = "position"


@dataclass(frozen=True)
class InputLimits:
    """Input limits applied to what reaches the plant (not seen by the controller).

    ``lim(u)``: first per-channel saturation ``v = clip(u, lower, upper)``, then each
    :class:`RelativeChain` in order.

    Attributes
    ----------
    lower, upper : ndarray, shape (m,)
        Per-channel bounds on the input (``-inf``/``inf`` for none).
    chains : tuple of RelativeChain
    """

    lower: np.ndarray
    upper: np.ndarray
    chains: tuple = ()

    @classmethod
    def build(cls, m: int, *, lower=None, upper=None, bound=None,
              chains: Sequence[RelativeChain] = ()) -> "InputLimits":
        """Validated limits for ``m`` inputs.

        Parameters
        ----------
        m : int
            Number of inputs.
        lower, upper : float or array_like, optional
            Per-channel bounds (default unbounded).
        bound : float or array_like, optional
            Symmetric bound: ``lower = -bound``, ``upper = bound``.
        chains : sequence of RelativeChain

        Raises
        ------
        DesignError
            On bad shapes, ``lower > upper``, bad channel indices or limits ≤ 0.
        """
        if bound is not None:
            if lower is not None or upper is not None:
                raise DesignError("give either bound or lower/upper", key="simulate.limits")
            b = np.broadcast_to(np.asarray(bound, dtype=float), (m,))
            lower, upper = -b, b
        lo = np.full(m, -np.inf) if lower is None else np.asarray(lower, dtype=float)
        hi = np.full(m, np.inf) if upper is None else np.asarray(upper, dtype=float)
        if lo.ndim > 1 or hi.ndim > 1 or lo.size not in (1, m) or hi.size not in (1, m):
            raise DesignError(f"bounds must be scalars or have {m} entries", key="simulate.limits")
        lo, hi = np.broadcast_to(lo, (m,)).copy(), np.broadcast_to(hi, (m,)).copy()
        if np.isnan(lo).any() or np.isnan(hi).any() or np.any(lo > hi):
            raise DesignError("input bounds must satisfy lower <= upper", key="simulate.limits")
        out = []
        for ch in chains:
            idx = tuple(int(i) for i in ch.channels)
            steps = tuple(float(r) for r in np.atleast_1d(ch.max_step))
            if len(steps) == 1 and len(idx) > 2:
                steps = steps * (len(idx) - 1)
            if ch.mode not in ("position", "difference"):
                raise DesignError(f"chain mode must be 'position' or 'difference', got {ch.mode!r}",
                                  key="simulate.limits")
            if len(idx) < 2 or len(steps) != len(idx) - 1 or len(set(idx)) != len(idx) \
                    or min(idx) < 0 or max(idx) >= m:
                raise DesignError(f"chain {idx} must list >= 2 distinct inputs in 0..{m - 1} and "
                                  "one max_step per link", key="simulate.limits")
            if not all(r > 0 for r in steps):
                raise DesignError("chain max_step must be > 0", key="simulate.limits")
            out.append(RelativeChain(idx, steps, ch.mode))
        return cls(lo, hi, tuple(out))

    def apply(self, u) -> np.ndarray:
        """Applied input ``lim(u)`` for ``u`` of shape ``(..., m)``.

        First the per-channel clip to ``[lower, upper]``, then every chain in order
        (Eq. 33 for :func:`eq33_limits`).  This is what the plant receives; the controller
        and, by default, the observer see the unlimited ``u`` (Section IV.A).

        Parameters
        ----------
        u : array_like, shape (..., m)
            Commanded input, last axis the ``m`` input channels [units of ``u``, e.g. deg
            for the flaps of Eq. (33)]; any leading (batch, time) axes.

        Returns
        -------
        ndarray, shape (..., m)
            Limited input in the same channel convention as ``u`` (for a
            ``"difference"`` chain its channels stay differences; see :meth:`positions`).

        Examples
        --------
        >>> lim = eq33_limits(4)                        # ±35° first flap, ±2° neighbours
        >>> lim.apply([40.0, 5.0, -1.0, 0.0])
        array([35.,  2., -1.,  0.])
        >>> InputLimits.build(2, bound=1.0).apply([[2.0, -0.5], [0.3, -3.0]])
        array([[ 1. , -0.5],
               [ 0.3, -1. ]])
        """
        v = np.clip(np.asarray(u, dtype=float), self.lower, self.upper)
        for ch in self.chains:
            idx = ch.channels
            if ch.mode == "difference":
                for i, r in zip(idx[1:], ch.max_step):
                    v[..., i] = np.clip(v[..., i], -r, r)
            else:
                for prev, i, r in zip(idx[:-1], idx[1:], ch.max_step):
                    v[..., i] = v[..., prev] + np.clip(v[..., i] - v[..., prev], -r, r)
        return v

    def positions(self, u_applied) -> np.ndarray:
        """Surface positions of an applied input (running sums along "difference" chains).

        Along each ``"difference"`` chain (Eq. 33: ``[u_1, δ_2, δ_3, δ_4]``) the position of
        surface ``j`` is ``u_1 + δ_2 + … + δ_j``; all other channels (including those of
        ``"position"`` chains) are returned unchanged.

        Parameters
        ----------
        u_applied : array_like, shape (..., m)
            Applied input, e.g. from :meth:`apply` or ``SimulationResult.u_applied``
            [units of ``u``, e.g. deg]; any leading axes.

        Returns
        -------
        ndarray, shape (..., m)
            A new array of absolute surface positions [units of ``u``].

        Examples
        --------
        >>> lim = eq33_limits(4)
        >>> lim.positions(lim.apply([40.0, 5.0, -1.0, 0.0]))
        array([35., 37., 36., 36.])
        """
        d = np.array(u_applied, dtype=float)
        for ch in self.chains:
            if ch.mode == "difference":
                idx = list(ch.channels)
                d[..., idx] = np.cumsum(d[..., idx], axis=-1)
        return d


def eq33_limits(m: int, channels=(0, 1, 2, 3), *, absolute: float = 35.0,
                relative: float = 2.0, mode: str = "difference") -> InputLimits:
    """The flap limits of Eq. (33): first flap ``±absolute``, neighbours ``±relative``.

    Parameters
    ----------
    m : int
        Number of plant inputs.
    channels : sequence of int
        Flap channels in chain order (default flaps 1-4 as inputs 0-3).
    absolute, relative : float
        Limits in the units of ``u`` (the paper: 35° and 2°).
    mode : {"difference", "position"}
        ``"difference"``: the paper's channels ``[u_1, δ_2, δ_3, δ_4]`` (differences);
        ``"position"``: all channels are absolute flap deflections (each also ``±absolute``).
    """
    ch = tuple(int(i) for i in channels)
    lo = np.full(m, -np.inf)
    hi = np.full(m, np.inf)
    if mode == "difference":
        lo[ch[0]], hi[ch[0]] = -absolute, absolute
    else:
        lo[list(ch)], hi[list(ch)] = -absolute, absolute
    return InputLimits.build(m, lower=lo, upper=hi,
                             chains=[RelativeChain(ch, (relative,) * (len(ch) - 1), mode)])
