"""Figure of the ``delta_boundary`` curves over the exact stable map of the δ plane."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import ListedColormap

from .common import linear_edges, new_figure
from ..sweeps.delta_boundary import DeltaBoundaryResult

__all__ = ["delta_boundary_figure"]


def delta_boundary_figure(db: DeltaBoundaryResult, *, name: str = ""):
    """The stable map over the two δ axes at the fixed ν with the exact boundary curves.

    Parameters
    ----------
    db : DeltaBoundaryResult
    name : str
        Title prefix (the config name).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> fig = delta_boundary_figure(db)              # doctest: +SKIP
    """
    a, b = db.axes
    fig = new_figure((5.6, 4.6), layout="constrained")
    ax = fig.subplots()
    ia, ib = np.argsort(a.values), np.argsort(b.values)
    st = db.stable[np.ix_(ia, ib)].astype(float)
    ax.pcolormesh(linear_edges(a.values[ia]), linear_edges(b.values[ib]), st.T,
                  cmap=ListedColormap(["#f4c7c3", "#cde8cd"]),
                  vmin=0, vmax=1, shading="flat")
    for k, c in enumerate(db.curves):
        ax.plot(c[:, 0], c[:, 1], "-", color="k", lw=1.4,
                label="exact boundary" if k == 0 else None)
    ax.set_xlabel(a.name.replace("delta_", "δ"))
    ax.set_ylabel(b.name.replace("delta_", "δ"))
    nu = (f"ν = {db.nu_x:.4g}" if db.nu_x == db.nu_y else
          f"ν_x = {db.nu_x:.4g}, ν_y = {db.nu_y:.4g}")
    ax.set_title(f"{name + ': ' if name else ''}stable (green) at {nu}", fontsize=10)
    if db.curves:
        ax.legend(fontsize=8, loc="best")
    return fig
