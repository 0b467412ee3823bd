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

    The canvas is cropped/grown to the drawn content (``bbox_inches="tight"``, 0.05 in
    padding), so a figure-level legend or title wider than the axes is kept.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure; it is closed (``plt.close(fig)``) after a successful save.
    path : str or Path
        Target ``.png`` file (replaced atomically, see :func:`~ocmsweep.io.hdf5.atomic_path`).
    dpi : int, optional
        Resolution [dots per inch] (default 130).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ConfigError
        If ``path`` is a directory or cannot be written (key ``--out``); the figure is
        then left open.

    Examples
    --------
    >>> import matplotlib.pyplot as plt, tempfile, pathlib
    >>> fig, ax = plt.subplots(figsize=(2, 2))
    >>> _ = ax.plot([0, 1], [0, 1])
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = save_figure(fig, pathlib.Path(d) / "a.png")
    ...     print(p.name, p.read_bytes()[1:4], plt.fignum_exists(fig.number))
    a.png b'PNG' False
    """
    path = Path(path)
    with atomic_path(path) as tmp:
        # "tight": the canvas grows to hold a figure-level legend or title wider than the axes
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight", pad_inches=0.05)
    plt.close(fig)
    return path


def fmt(v, digits: int = 4) -> str:
    """A number for a label: ``g`` format, ``∞`` for infinity.

    Parameters
    ----------
    v : float
        The value (converted with ``float``); ±∞ is written ``∞`` / ``−∞``.
    digits : int, optional
        Significant digits of the ``g`` format (default 4).

    Returns
    -------
    str
        The label text.

    Examples
    --------
    >>> fmt(1.17674), fmt(float("inf")), fmt(float("-inf"))
    ('1.177', '∞', '−∞')
    >>> fmt(1.17674, 3), fmt(2e-5), fmt(3)
    ('1.18', '2e-05', '3')
    """
    v = float(v)
    if np.isinf(v):
        return "∞" if v > 0 else "−∞"
    return f"{v:.{digits}g}"


def scenario_label(params: dict, gain_norm=None, *, skip=()) -> str:
    """Panel title from scenario parameters (δ·, ρ) and, when given, ``||L||_2``.

    Parameters
    ----------
    params : dict
        Scenario parameters in order, e.g. ``{"delta_B": -0.05, "rho": 0.01}``;
        ``delta_A`` … ``delta_D`` and ``rho`` get their mathtext symbols, other names are
        written as they are; ``rho`` ``None`` or ``inf`` reads "no LTR".  Values are
        numbers (``g`` format).
    gain_norm : float, optional
        Observer-gain norm ``||L||_2``, appended with 3 significant digits when given.
    skip : iterable of str, optional
        Parameter names to leave out (e.g. axes with a single value, named in the
        figure title instead).

    Returns
    -------
    str
        Comma-separated label (matplotlib mathtext).

    Examples
    --------
    >>> scenario_label({"delta_B": -0.05, "rho": float("inf")}, 9.53)
    '$\\\\delta_B$ = -0.05, no LTR, $\\\\|L\\\\|_2$ = 9.53'
    >>> scenario_label({"delta_B": -0.05, "rho": 0.01, "nu_x": 2.0}, skip=("nu_x",))
    '$\\\\delta_B$ = -0.05, $\\\\rho$ = 0.01'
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

    Used to move a value shared by every panel (e.g. ``||L||_2``) into the figure title.

    Parameters
    ----------
    values : array_like of float
        The values (NaNs compare equal to each other).
    rtol : float, optional
        Relative tolerance of the comparison with the first value (no absolute tolerance;
        default 1e-9).

    Returns
    -------
    tuple of (bool, float or None)
        ``(True, float(values[0]))`` when all agree, else ``(False, None)``; an empty
        ``values`` gives ``(False, None)``.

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

    :func:`linear_edges` of ``log10(centres)``, so the edges are geometric midpoints and a
    single sample gets half a decade either side.

    Parameters
    ----------
    centres : array_like of float, shape (n,)
        Positive, sorted sample values (e.g. a log-spaced ``nu_x`` axis), n ≥ 1.

    Returns
    -------
    ndarray, shape (n + 1,)
        Cell edges.

    Examples
    --------
    >>> log_edges([1.0, 10.0, 100.0]).round(3).tolist()
    [0.316, 3.162, 31.623, 316.228]
    >>> log_edges([5.0]).round(3).tolist()
    [1.581, 15.811]
    """
    c = np.log10(np.asarray(centres, dtype=float))
    return 10.0 ** linear_edges(c)


def linear_edges(centres) -> np.ndarray:
    """Cell edges of an axis: midpoints, ends mirrored (one sample: ±0.5).

    Parameters
    ----------
    centres : array_like of float, shape (n,)
        Sorted sample values, n ≥ 1.

    Returns
    -------
    ndarray, shape (n + 1,)
        Midpoints between neighbours, with the first and last edge mirrored about the
        first and last sample.

    Raises
    ------
    IndexError
        If ``centres`` is empty.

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
    """Legend patches for the stable (blue) and unstable (white) shades.

    Parameters
    ----------
    stable_label : str, optional
        Legend text of the :data:`STABLE_COLOUR` patch (default ``"stable"``).
    unstable_label : str, optional
        Legend text of the :data:`UNSTABLE_COLOUR` patch (default ``"unstable"``).

    Returns
    -------
    list of matplotlib.patches.Patch
        ``[stable, unstable]``, grey-edged, for ``legend(handles=...)``.

    Examples
    --------
    >>> h = stability_handles("stable (10 modes)", "flutter")
    >>> [p.get_label() for p in h], h[0].get_facecolor()[:3] == STABLE_CMAP(1.0)[:3]
    (['stable (10 modes)', 'flutter'], True)
    """
    return [Patch(facecolor=STABLE_COLOUR, edgecolor="0.5", label=stable_label),
            Patch(facecolor=UNSTABLE_COLOUR, edgecolor="0.5", label=unstable_label)]
