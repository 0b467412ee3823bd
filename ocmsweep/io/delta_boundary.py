"""The ``delta_boundary`` curves in the region HDF5 file (called inside its atomic write)."""

from __future__ import annotations

import numpy as np

from ..sweeps.delta_boundary import DeltaBoundaryResult
from .hdf5 import write_scale, write_variable

__all__ = ["write_delta_boundary", "delta_boundary_json"]


def write_delta_boundary(f, db: DeltaBoundaryResult) -> None:
    """Add the curves to an open region file (its ``delta_*`` scales exist already).

    Datasets: ``delta_boundary_stable`` (flag) over the two ``delta_*`` scales (exact, at the
    fixed ν); ``delta_boundary_points`` over (``db_point``, ``db_coordinate``), the curves
    one after another, and ``delta_boundary_curve_start`` over ``db_curve`` (index of each
    curve's first point).  Attributes ``delta_boundary_nu_x``, ``_nu_y``, ``_s``,
    ``_max_residual``.

    Parameters
    ----------
    f : h5py.File
        The open region file (:func:`ocmsweep.io.hdf5.write_region` with ``extra``).
    db : DeltaBoundaryResult

    Examples
    --------
    >>> write_delta_boundary                     # doctest: +ELLIPSIS
    <function write_delta_boundary at ...>
    """
    a, b = db.axes
    f.attrs["delta_boundary_nu_x"] = db.nu_x
    f.attrs["delta_boundary_nu_y"] = db.nu_y
    f.attrs["delta_boundary_s"] = db.s
    f.attrs["delta_boundary_max_residual"] = db.max_residual
    write_variable(f, "delta_boundary_stable", db.stable.astype(np.int8), [a.name, b.name],
                   "1", "stable at the fixed nu",
                   description="1 where A_cl_inf is stable at delta_boundary's nu (exact)",
                   flag_values=np.array([0, 1], dtype=np.int8), flag_meanings="unstable stable")
    pts = np.vstack(db.curves) if db.curves else np.empty((0, 2))
    write_scale(f, "db_point", np.arange(len(pts)), "1", "curve point",
                description="points of the delta_boundary curves, curve after curve")
    write_scale(f, "db_coordinate", np.array([a.name, b.name]), "1", "coordinate")
    write_variable(f, "delta_boundary_points", pts, ["db_point", "db_coordinate"], "1",
                   "boundary point", description="(delta_a, delta_b) with |max Re eig(A_cl_inf)|"
                   " <= 1e-10 at the fixed nu (continuation of the imaginary-axis crossing)")
    starts = np.cumsum([0] + [len(c) for c in db.curves[:-1]]).astype(np.int64)
    write_scale(f, "db_curve", np.arange(len(db.curves)), "1", "curve")
    write_variable(f, "delta_boundary_curve_start", starts[:len(db.curves)], ["db_curve"], "1",
                   "first point", description="index into db_point of each curve's first point")


def delta_boundary_json(db: DeltaBoundaryResult) -> list:
    """The curves as ``[[[d_a, d_b], ...], ...]`` (the region summary's ``delta_boundary``).

    Parameters
    ----------
    db : DeltaBoundaryResult

    Returns
    -------
    list

    Examples
    --------
    >>> import numpy as np
    >>> from ocmsweep.sweeps.delta_boundary import DeltaBoundaryResult
    >>> db = DeltaBoundaryResult((), 1.0, 1.0, 2.0, np.zeros((2, 2), bool),
    ...                          [np.array([[0.0, -0.1], [0.05, -0.05]])])
    >>> delta_boundary_json(db)
    [[[0.0, -0.1], [0.05, -0.05]]]
    """
    return [[[float(x), float(y)] for x, y in c] for c in db.curves]
