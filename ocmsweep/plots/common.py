"""Shared plotting pieces: colours, scenario labels, log-axis cell edges, atomic PNG saving,
figures that pyplot does not hold, and a fixed (layout-engine free) grid of panels.

Nothing here computes a result; these helpers only format and lay out what results hold.

Every figure of :mod:`ocmsweep.plots` is a :class:`matplotlib.figure.Figure` made by
:func:`new_figure`: it is never registered with ``pyplot``, so a notebook shows a returned
figure once (through its display hook) and nothing has to be closed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure as MplFigure
from matplotlib.path import Path as MplPath
from matplotlib.patches import Patch
from matplotlib.ticker import FixedFormatter, FixedLocator, NullLocator

from ..io.hdf5 import atomic_path

__all__ = ["STABLE_COLOUR", "UNSTABLE_COLOUR", "BOUNDARY_COLOUR", "CRITICAL_COLOUR",
           "STABLE_CMAP", "new_figure", "panel_grid", "legend_and_title", "decade_ticks",
           "save_figure", "scenario_label", "common_and_varying", "log_edges",
           "linear_edges", "stability_handles", "stable_cells_path", "fmt"]

STABLE_COLOUR = "#9ecae1"
UNSTABLE_COLOUR = "#ffffff"
BOUNDARY_COLOUR = "k"
CRITICAL_COLOUR = "crimson"
STABLE_CMAP = ListedColormap([UNSTABLE_COLOUR, STABLE_COLOUR])

_SYMBOLS = {"delta_A": r"$\delta_A$", "delta_B": r"$\delta_B$", "delta_C": r"$\delta_C$",
            "delta_D": r"$\delta_D$", "rho": r"$\rho$"}


class Figure(MplFigure):
    """A :class:`matplotlib.figure.Figure` that shows itself in IPython/Jupyter.

    Not registered with ``pyplot``, so no inline backend displays it a second time; its
    ``_repr_png_`` draws it when it is the last value of a cell (with the inline backend
    active its figure formatter is used instead: still one image).

    Examples
    --------
    >>> fig = new_figure((2, 2))
    >>> fig._repr_png_()[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
    True
    """

    def _repr_png_(self) -> bytes:
        import io
        buf = io.BytesIO()
        self.savefig(buf, format="png", dpi=100, bbox_inches="tight")
        return buf.getvalue()



def new_figure(figsize, **kwargs) -> Figure:
    """A figure on its own Agg canvas, not registered with ``pyplot``.

    ``pyplot`` keeps no reference to it: returned as the last value of a notebook cell it
    is shown once, and it is garbage-collected like any object (nothing to close).

    Parameters
    ----------
    figsize : (float, float)
        Width and height [in].
    **kwargs
        Passed to :class:`matplotlib.figure.Figure` (e.g. ``layout="constrained"``).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import matplotlib.pyplot as plt
    >>> fig = new_figure((2, 2))
    >>> _ = fig.subplots().plot([0, 1], [0, 1])
    >>> plt.get_fignums(), type(fig.canvas).__name__
    ([], 'FigureCanvasAgg')
    """
    fig = Figure(figsize=figsize, **kwargs)
    FigureCanvasAgg(fig)
    return fig


def panel_grid(nrow: int, ncol: int, *, n=None, panel=(3.0, 2.6), left=0.7, right=0.25,
               wgap=0.25, hgap=0.85, top=0.5, bottom=0.55, sharex=True, sharey=True):
    """A figure of ``nrow × ncol`` equal panels laid out once, in inches (no layout engine).

    A layout engine (constrained/tight) measures every tick label of every axes at each
    draw, which dominates the drawing time of many-panel figures; here the margins are
    fixed: ``left`` holds the y tick labels and label, ``hgap`` a panel title above and x
    tick labels below each panel, ``top`` the figure title, ``bottom`` the x labels and a
    figure legend (:func:`legend_and_title` grows both for the figure's legend and title).

    Parameters
    ----------
    nrow, ncol : int
        Grid shape (≥ 1).
    n : int, optional
        Number of panels, filled row by row (default ``nrow * ncol``); the cells after
        the ``n``-th stay empty (no axes is made for them).
    panel : (float, float), optional
        Width and height of one panel [in].
    left, right, wgap, hgap, top, bottom : float, optional
        Margins and gaps between panels [in].
    sharex, sharey : bool, optional
        Share the x / y axis between all panels.

    Returns
    -------
    fig : matplotlib.figure.Figure
        From :func:`new_figure`, sized to hold the grid.
    axes : list of Axes
        ``n`` axes in row-major order.

    Examples
    --------
    >>> fig, axes = panel_grid(2, 3, n=5, panel=(2.0, 1.5))
    >>> len(axes), [round(float(v), 2) for v in fig.get_size_inches()]
    (5, [7.45, 4.9])
    """
    pw, ph = panel
    n = nrow * ncol if n is None else n
    W = left + right + ncol * pw + (ncol - 1) * wgap
    H = top + bottom + nrow * ph + (nrow - 1) * hgap
    fig = new_figure((W, H))
    gs = fig.add_gridspec(nrow, ncol, left=left / W, right=1 - right / W, bottom=bottom / H,
                          top=1 - top / H, wspace=wgap / pw, hspace=hgap / ph)
    axes = []
    for k in range(n):
        first = axes[0] if axes else None
        axes.append(fig.add_subplot(gs[k // ncol, k % ncol], sharex=first if sharex else None,
                                    sharey=first if sharey else None))
    return fig, axes


def legend_and_title(fig, handles, *, ncol: int, title: str, fontsize=8, title_size=10,
                     pad=0.08):
    """A figure legend centred below the panels and a title above them, inside the canvas.

    Both are measured once: the legend's ``ncol`` is reduced until it fits the figure
    width; the figure widens when the title or a one-column legend is wider, and grows at
    the bottom by the legend height and at the top by the title height, the panels keeping
    their size in inches.  Legend and title therefore lie inside the figure, so
    ``savefig`` with or without ``bbox_inches="tight"`` keeps them.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        From :func:`panel_grid` (its axes on one grid, no layout engine); its ``top``
        margin holds the panel titles only.
    handles : list of Artist
        Legend handles carrying their labels.
    ncol : int
        Largest number of legend columns.
    title : str
        Figure title (``fig.suptitle``; may have several lines).
    fontsize, title_size : float, optional
        Legend and title font sizes [pt].
    pad : float, optional
        Space below the legend and above the title [in].

    Returns
    -------
    matplotlib.legend.Legend

    Examples
    --------
    >>> fig, _ = panel_grid(1, 1, panel=(1.5, 1.5))
    >>> leg = legend_and_title(fig, stability_handles("a long legend entry", "another one"),
    ...                        ncol=2, title="a title wider than the one small panel")
    >>> r = fig.canvas.get_renderer()
    >>> [bool(fig.bbox.contains(*a.get_window_extent(r).corners()[k]))
    ...  for a in (leg, fig._suptitle) for k in (0, 3)]
    [True, True, True, True]
    """
    W, H = fig.get_size_inches()
    gs = fig.axes[0].get_gridspec()
    left_in, right_in = gs.left * W, (1 - gs.right) * W
    bottom_in, top_in = gs.bottom * H, (1 - gs.top) * H
    renderer = fig.canvas.get_renderer()
    for n in range(max(1, ncol), 0, -1):
        leg = fig.legend(handles=handles, loc="lower center", ncol=n, fontsize=fontsize,
                         frameon=False, borderaxespad=0)
        w, h = (leg.get_window_extent(renderer).size / fig.dpi)
        if w <= W - 0.1 or n == 1:
            break
        leg.remove()
    sup = fig.suptitle(title, fontsize=title_size, va="top")
    w_t, h_t = sup.get_window_extent(renderer).size / fig.dpi
    new_W = max(W, w + 0.2, w_t + 0.2)
    new_H = H + h + pad + h_t + pad
    extra_w = new_W - W
    fig.set_size_inches(new_W, new_H)
    gs.update(left=(left_in + extra_w / 2) / new_W, right=1 - (right_in + extra_w / 2) / new_W,
              bottom=(bottom_in + h + pad) / new_H, top=1 - (top_in + h_t + pad) / new_H)
    for ax in fig.axes:                  # GridSpec.update moves only pyplot's figures' axes
        ax.set_position(ax.get_subplotspec().get_position(fig))
    leg.set_bbox_to_anchor((0.5, pad / new_H), transform=fig.transFigure)
    sup.set_y(1 - pad / new_H)
    return leg


def decade_ticks(axis, lo: float, hi: float) -> None:
    """Major ticks at the decades of a log axis and no minor ticks (over ≥ 2 decades).

    Minor ticks of a log axis are eight Tick objects per decade, each measured and drawn;
    across many panels they cost more than the data.  At most five decades are labelled
    (every second one over 5-9 decades), as plain text ``10⁻³`` with Unicode superscripts
    (no mathtext to typeset).  Over fewer than two decades the default locators are kept
    (a decade-only axis would have too few ticks to read).

    Parameters
    ----------
    axis : matplotlib.axis.Axis
        ``ax.xaxis`` or ``ax.yaxis`` of a log-scaled axes.
    lo, hi : float
        Axis limits (> 0).

    Examples
    --------
    >>> fig = new_figure((2, 2))
    >>> ax = fig.subplots()
    >>> ax.set_xscale("log")
    >>> decade_ticks(ax.xaxis, 1e-3, 1e3)
    >>> ax.get_xticks().tolist(), type(ax.xaxis.get_minor_locator()).__name__
    ([0.001, 0.1, 10.0, 1000.0], 'NullLocator')
    >>> [ax.xaxis.get_major_formatter()(v, i) for i, v in enumerate(ax.get_xticks())]
    ['10⁻³', '10⁻¹', '10¹', '10³']
    """
    if hi / lo < 100.0:
        return
    k = np.arange(np.ceil(np.log10(lo) - 1e-9), np.floor(np.log10(hi) + 1e-9) + 1)
    k = k[::int(np.ceil(k.size / 5))]                      # at most 5 labelled decades
    axis.set_major_locator(FixedLocator(10.0 ** k))
    axis.set_major_formatter(FixedFormatter([_power_of_ten(int(e)) for e in k]))
    axis.set_minor_locator(NullLocator())


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _power_of_ten(e: int) -> str:
    """``10⁻³``: plain text with Unicode superscripts (no mathtext to typeset per label)."""
    return "10" + str(e).translate(_SUPERSCRIPT)


def save_figure(fig, path, dpi: int = 130) -> Path:
    """Save ``fig`` as PNG atomically (temporary file renamed into place).

    A figure with a layout engine (constrained) is cropped/grown to the drawn content
    (``bbox_inches="tight"``, 0.05 in padding), so a figure-level legend or title wider
    than the axes is kept.  A figure laid out once in inches (:func:`panel_grid`,
    :func:`legend_and_title`; no layout engine) already holds everything inside its canvas
    and is saved as it is, in one draw instead of two.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (from :func:`new_figure`: pyplot holds no reference, so nothing is
        left open).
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
        If ``path`` is a directory or cannot be written (key ``--out``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> fig = new_figure((2, 2))
    >>> _ = fig.subplots().plot([0, 1], [0, 1])
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = save_figure(fig, pathlib.Path(d) / "a.png")
    ...     print(p.name, p.read_bytes()[1:4])
    a.png b'PNG'
    """
    path = Path(path)
    # a figure laid out by panel_grid/legend_and_title (no layout engine) holds everything
    # inside its canvas: saved as it is, in one draw; others are cropped/grown to fit
    tight = fig.get_layout_engine() is not None
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight" if tight else None,
                    pad_inches=0.05)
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


def stable_cells_path(x_edges, y_edges, mask) -> MplPath:
    """The cells ``mask[i, j]`` (x cell i, y cell j) as one path of merged rectangles.

    Each y row's runs of consecutive cells become one rectangle, and consecutive rows with
    the same runs are merged into one; the union is exactly the set of cells a
    ``pcolormesh(x_edges, y_edges, mask.T)`` would colour, in a handful of rectangles
    instead of one quadrilateral per cell.

    Parameters
    ----------
    x_edges : array_like, shape (nx + 1,)
        Cell edges along x (sorted).
    y_edges : array_like, shape (ny + 1,)
        Cell edges along y (sorted).
    mask : array_like of bool, shape (nx, ny)
        The cells to cover.

    Returns
    -------
    matplotlib.path.Path
        Closed rectangles (5 vertices each), none for an all-false ``mask``.

    Examples
    --------
    An L-shaped set of three cells on a 2 × 2 grid is two rectangles: the bottom row
    (both cells) and the top row's left cell:

    >>> p = stable_cells_path([0, 1, 2], [0, 1, 2], [[True, True], [True, False]])
    >>> p.vertices.reshape(-1, 5, 2)[:, :4].tolist()
    [[[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]], [[0.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]]]
    """
    xe = np.asarray(x_edges, dtype=float)
    ye = np.asarray(y_edges, dtype=float)
    m = np.asarray(mask, dtype=bool)
    rects = []                                   # (x0, x1, y0, y1)
    open_runs = {}                               # run (i0, i1) -> first row j0
    prev = ()
    for j in range(m.shape[1] + 1):
        if 0 < j < m.shape[1] and np.array_equal(m[:, j], m[:, j - 1]):
            continue                             # same cells as the row below
        runs = ()
        if j < m.shape[1]:
            d = np.diff(np.concatenate([[0], m[:, j].astype(np.int8), [0]]))
            runs = tuple(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))
        if runs != prev:                         # the block of identical rows ends here
            for i0, i1 in prev:
                rects.append((xe[i0], xe[i1], ye[open_runs[(i0, i1)]], ye[j]))
            open_runs = {r: j for r in runs}
            prev = runs
    if not rects:
        return MplPath(np.zeros((0, 2)))
    r = np.array(rects)
    verts = np.stack([r[:, [0, 2]], r[:, [1, 2]], r[:, [1, 3]], r[:, [0, 3]], r[:, [0, 2]]],
                     axis=1).reshape(-1, 2)
    codes = np.tile([MplPath.MOVETO, MplPath.LINETO, MplPath.LINETO, MplPath.LINETO,
                     MplPath.CLOSEPOLY], len(rects))
    return MplPath(verts, codes)
