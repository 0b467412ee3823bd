"""Shared plotting pieces: colours, scenario labels, log-axis cell edges, atomic PNG saving.

Nothing here computes a result; these helpers only format and lay out what results hold.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from ..io.hdf5 import atomic_path

__all__ = ["STABLE_COLOUR", "UNSTABLE_COLOUR", "BOUNDARY_COLOUR", "CRITICAL_COLOUR",
           "STABLE_CMAP", "save_figure", "scenario_label", "common_and_varying", "log_edges",
           "linear_edges", "stability_handles", "fmt"]

STABLE_COLOUR = "#9ecae1"
UNSTABLE_COLOUR = "#ffffff"
BOUNDARY_COLOUR = "k"
CRITICAL_COLOUR = "crimson"
STABLE_CMAP = ListedColormap([UNSTABLE_COLOUR, STABLE_COLOUR])

_SYMBOLS = {"delta_A": r"$\delta_A$", "delta_B": r"$\delta_B$", "delta_C": r"$\delta_C$",
            "delta_D": r"$\delta_D$", "rho": r"$\rho$"}


def save_figure(fig, path, dpi: int = 130) -> Path:
    """Save ``fig`` as PNG atomically (temporary file renamed into place) and close it.

    Examples
    --------
    >>> import matplotlib.pyplot as plt, tempfile, pathlib
    >>> fig = plt.figure()
    >>> p = save_figure(fig, pathlib.Path(tempfile.mkdtemp()) / "a.png")
    >>> p.name
    'a.png'
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        # "tight": the canvas grows to hold a figure-level legend or title wider than the axes
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight", pad_inches=0.05)
    plt.close(fig)
    return path


def fmt(v, digits: int = 4) -> str:
    """A number for a label: ``g`` format, ``∞`` for infinity.

    Examples
    --------
    >>> fmt(1.17674), fmt(float("inf"))
    ('1.177', '∞')
    """
    v = float(v)
    if np.isinf(v):
        return "∞" if v > 0 else "−∞"
    return f"{v:.{digits}g}"


def scenario_label(params: dict, gain_norm=None, *, skip=()) -> str:
    """Panel title from scenario parameters (δ·, ρ) and, when given, ``||L||_2``.

    Examples
    --------
    >>> scenario_label({"delta_B": -0.05, "rho": float("inf")}, 9.53)
    '$\\\\delta_B$ = -0.05, no LTR, $\\\\|L\\\\|_2$ = 9.53'
    """
    parts = []
    for k, v in params.items():
        if k in skip:
            continue
        if k == "rho":
            parts.append("no LTR" if v is None or np.isinf(v) else rf"$\rho$ = {v:g}")
        else:
            parts.append(f"{_SYMBOLS.get(k, k)} = {v:g}")
    if gain_norm is not None:
        parts.append(rf"$\|L\|_2$ = {gain_norm:.3g}")
    return ", ".join(parts)


def common_and_varying(values, rtol: float = 1e-9):
    """``(True, v)`` when every value equals the first (within ``rtol``), else ``(False, None)``.

    Examples
    --------
    >>> common_and_varying([9.53, 9.53])
    (True, 9.53)
    >>> common_and_varying([1.0, 2.0])
    (False, None)
    """
    v = np.asarray(values, dtype=float)
    if v.size and np.allclose(v, v[0], rtol=rtol, atol=0, equal_nan=True):
        return True, float(v[0])
    return False, None


def log_edges(centres) -> np.ndarray:
    """Cell edges of a log-spaced axis: geometric midpoints, ends mirrored (for pcolormesh).

    Examples
    --------
    >>> log_edges([1.0, 10.0, 100.0]).round(3).tolist()
    [0.316, 3.162, 31.623, 316.228]
    """
    c = np.log10(np.asarray(centres, dtype=float))
    return 10.0 ** linear_edges(c)


def linear_edges(centres) -> np.ndarray:
    """Cell edges of an axis: midpoints, ends mirrored (one sample: ±0.5).

    Examples
    --------
    >>> linear_edges([0.0, 1.0, 3.0]).tolist()
    [-0.5, 0.5, 2.0, 4.0]
    """
    c = np.asarray(centres, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])


def stability_handles(stable_label="stable", unstable_label="unstable") -> list:
    """Legend patches for the stable (blue) and unstable (white) shades."""
    return [Patch(facecolor=STABLE_COLOUR, edgecolor="0.5", label=stable_label),
            Patch(facecolor=UNSTABLE_COLOUR, edgecolor="0.5", label=unstable_label)]
