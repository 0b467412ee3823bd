"""Clamped wing as a beam in bending and torsion: finite elements and free-vibration modes.

The wing is a straight beam along the elastic axis (EA), clamped at the root ``y = 0`` and
free at the tip ``y = L``.  Per unit span it has bending stiffness EI, torsional stiffness
GJ, mass m, mass moment of inertia I_alpha about the EA and a c.g. offset x_cg (positive
aft of the EA).  Displacement w is positive up, twist theta positive nose up, so a chord
point x aft of the EA moves up by ``w - x theta``.  Energies

    T = 1/2 int (m w'^2 - 2 m x_cg w' theta' + I_alpha theta'^2) dy   (' = d/dt)
    U = 1/2 int (EI w_yy^2 + GJ theta_y^2) dy

are discretized with Hermite-cubic bending and linear torsion elements (nodal DOFs
w, dw/dy, theta), integrated with 4-point Gauss quadrature (exact for properties linear in
y within an element).  Properties are given at span stations and interpolated linearly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ...errors import ConfigError

__all__ = ["BeamProperties", "PointMass", "BeamMatrices", "BeamModes", "uniform_beam",
           "beam_matrices", "beam_modes"]


@dataclass(frozen=True)
class BeamProperties:
    """Spanwise beam properties at stations ``y`` (root ``y[0] = 0`` to tip ``y[-1] = span``).

    Attributes
    ----------
    y : ndarray, shape (s,)
        Station positions along the EA [m], increasing, ``y[0] = 0``.
    EI : ndarray, shape (s,)
        Bending stiffness [N m^2].
    GJ : ndarray, shape (s,)
        Torsional stiffness [N m^2].
    mass : ndarray, shape (s,)
        Mass per unit span [kg/m].
    I_alpha : ndarray, shape (s,)
        Mass moment of inertia per unit span about the EA [kg m].
    x_cg : ndarray, shape (s,)
        Section c.g. offset, positive aft of the EA [m].
    """

    y: np.ndarray
    EI: np.ndarray
    GJ: np.ndarray
    mass: np.ndarray
    I_alpha: np.ndarray
    x_cg: np.ndarray

    @classmethod
    def from_stations(cls, y, EI, GJ, mass, I_alpha, x_cg, *,
                      key: str = "model.wing") -> "BeamProperties":
        """Validated properties; scalars are broadcast to all stations.

        The returned arrays are read-only copies.

        Parameters
        ----------
        y : array_like, shape (s,)
            Span stations along the EA [m], at least 2, strictly increasing, ``y[0] = 0``
            (the clamped root); ``y[-1]`` is the span.
        EI : float or array_like, shape (s,)
            Bending stiffness [N m^2], positive.
        GJ : float or array_like, shape (s,)
            Torsional stiffness [N m^2], positive.
        mass : float or array_like, shape (s,)
            Mass per unit span [kg/m], positive.
        I_alpha : float or array_like, shape (s,)
            Mass moment of inertia per unit span about the EA [kg m], positive and at least
            ``mass * x_cg**2``.
        x_cg : float or array_like, shape (s,)
            Section c.g. offset, positive aft of the EA [m] (any finite sign).
        key : str, optional
            Config key prefix of the errors (default ``"model.wing"``; an error names e.g.
            ``model.wing.EI``).

        Returns
        -------
        BeamProperties

        Raises
        ------
        ConfigError
            Non-positive stiffness, mass or inertia, a non-finite value, a property that is
            neither a scalar nor one value per station, stations not increasing from 0
            (``{key}.y``), or an inertia too small for the c.g. offset
            (``I_alpha < m x_cg^2``, ``{key}.I_alpha``).

        Examples
        --------
        A tapered beam with three stations; scalars are broadcast:

        >>> from ocmsweep.models.ase.beam import BeamProperties
        >>> p = BeamProperties.from_stations([0.0, 2.0, 4.0], EI=[4.0, 2.0, 1.0], GJ=3.0,
        ...                                  mass=[2.0, 1.5, 1.0], I_alpha=0.5, x_cg=0.1)
        >>> p.span, p.GJ.tolist()
        (4.0, [3.0, 3.0, 3.0])
        >>> BeamProperties.from_stations([0.0, 1.0], EI=1.0, GJ=1.0, mass=1.0,
        ...                              I_alpha=0.001, x_cg=0.1)
        Traceback (most recent call last):
        ...
        ocmsweep.errors.ConfigError: model.wing.I_alpha: must be at least mass * x_cg^2 (inertia about the EA includes the c.g. offset)
        """
        y = np.atleast_1d(np.asarray(y, dtype=float))
        if y.ndim != 1 or y.size < 2 or not np.all(np.isfinite(y)) or y[0] != 0.0 \
                or np.any(np.diff(y) <= 0):
            raise ConfigError("must be increasing span stations starting at 0 [m]",
                              key=f"{key}.y")
        out = {}
        for name, value, positive in (("EI", EI, True), ("GJ", GJ, True), ("mass", mass, True),
                                      ("I_alpha", I_alpha, True), ("x_cg", x_cg, False)):
            try:
                arr = np.broadcast_to(np.asarray(value, dtype=float), y.shape).copy()
            except (TypeError, ValueError):
                raise ConfigError(f"must be a number or {y.size} numbers (one per station)",
                                  key=f"{key}.{name}") from None
            if not np.all(np.isfinite(arr)):
                raise ConfigError("must be finite", key=f"{key}.{name}")
            if positive and np.any(arr <= 0):
                raise ConfigError(f"must be positive, got min {arr.min():g}",
                                  key=f"{key}.{name}")
            arr.flags.writeable = False
            out[name] = arr
        if np.any(out["I_alpha"] < out["mass"] * out["x_cg"] ** 2 * (1 - 1e-12)):
            raise ConfigError("must be at least mass * x_cg^2 (inertia about the EA includes "
                              "the c.g. offset)", key=f"{key}.I_alpha")
        y.flags.writeable = False
        return cls(y=y, **out)

    @property
    def span(self) -> float:
        """Beam length [m]."""
        return float(self.y[-1])

    def at(self, y) -> dict:
        """Linearly interpolated properties at positions ``y`` [m] (dict of arrays).

        Parameters
        ----------
        y : float or array_like
            Span positions [m]; outside ``[0, span]`` the end values are held
            (:func:`numpy.interp`).

        Returns
        -------
        dict
            ``{"EI", "GJ", "mass", "I_alpha", "x_cg"}`` -> arrays of the shape of ``y``, in
            the units of the attributes.

        Examples
        --------
        >>> from ocmsweep.models.ase.beam import BeamProperties
        >>> p = BeamProperties.from_stations([0.0, 2.0, 4.0], EI=[4.0, 2.0, 1.0], GJ=3.0,
        ...                                  mass=[2.0, 1.5, 1.0], I_alpha=0.5, x_cg=0.1)
        >>> q = p.at([1.0, 3.0])
        >>> q["EI"].tolist(), q["mass"].tolist()
        ([3.0, 1.5], [1.75, 1.25])
        """
        y = np.asarray(y, dtype=float)
        return {name: np.interp(y, self.y, getattr(self, name))
                for name in ("EI", "GJ", "mass", "I_alpha", "x_cg")}


@dataclass(frozen=True)
class PointMass:
    """A concentrated mass (engine and pylon, store) lumped at the nearest beam node.

    Attributes
    ----------
    y : float
        Span position [m].
    mass : float
        [kg].
    x_cg : float
        c.g. offset, positive aft of the EA [m] (negative: forward, e.g. an engine).
    I_cg : float
        Pitch moment of inertia about its own c.g. [kg m^2].
    """

    y: float
    mass: float
    x_cg: float = 0.0
    I_cg: float = 0.0


@dataclass(frozen=True)
class BeamMatrices:
    """Finite-element mass and stiffness matrices with the root DOFs removed.

    Attributes
    ----------
    M, K : ndarray, shape (3 n_e, 3 n_e)
        Mass [kg, kg m, kg m^2 blocks] and stiffness matrices; DOFs ordered per node
        (nodes 1..n_e) as (w [m], dw/dy [-], theta [rad]).
    nodes : ndarray, shape (n_e + 1,)
        Node positions including the clamped root [m].
    """

    M: np.ndarray
    K: np.ndarray
    nodes: np.ndarray


@dataclass(frozen=True)
class BeamModes:
    """Mass-normalized free-vibration modes of the clamped beam.

    Attributes
    ----------
    frequencies : ndarray, shape (n,)
        Natural frequencies [rad/s], ascending.
    nodes : ndarray, shape (n_e + 1,)
        Node positions [m] (root first).
    w, slope, theta : ndarray, shape (n_e + 1, n)
        Nodal bending displacement [m], slope [-] and twist [rad] per unit modal coordinate
        (modal coordinates have units sqrt(kg) m so that the modal mass is 1).
    torsion_fraction : ndarray, shape (n,)
        Share of each mode's kinetic energy in the I_alpha (torsion) term, in [0, 1]
        (ignoring the coupling term); near 0 for bending, near 1 for torsion modes.
    """

    frequencies: np.ndarray
    nodes: np.ndarray
    w: np.ndarray
    slope: np.ndarray
    theta: np.ndarray
    torsion_fraction: np.ndarray

    @property
    def n_modes(self) -> int:
        return self.frequencies.size

    def at(self, y) -> tuple[np.ndarray, np.ndarray]:
        """Mode shapes at positions ``y`` [m]: (w, theta), each of shape (len(y), n).

        Bending is interpolated with the element's Hermite cubics, twist linearly, i.e. with
        the finite-element shape functions themselves.

        Parameters
        ----------
        y : float or array_like
            Span positions [m], normally in ``[0, span]`` (outside, the first or last
            element's shape functions are extrapolated).

        Returns
        -------
        w : numpy.ndarray, shape (len(y), n)
            Bending displacement, positive up, per unit modal coordinate.
        theta : numpy.ndarray, shape (len(y), n)
            Twist [rad], positive nose up, per unit modal coordinate.

        Examples
        --------
        Uniform beam with unit properties: the mass-normalized first bending mode has tip
        deflection ``2 / sqrt(m L) = 2``; the first torsion mode has tip twist
        ``sqrt(2 / (I_alpha L)) = 1.414`` (1.417 with 10 linear torsion elements):

        >>> from ocmsweep.models.ase.beam import beam_modes, uniform_beam
        >>> modes = beam_modes(uniform_beam(1.0, 1.0, 1.0, 1.0, 1.0), n_modes=2, n_elements=10)
        >>> w, theta = modes.at([1.0])
        >>> w.shape
        (1, 2)
        >>> print(f"{w[0, 1]:.4f} {theta[0, 0]:.4f}")     # mode 0 is torsion, mode 1 bending
        2.0000 1.4171
        """
        y = np.atleast_1d(np.asarray(y, dtype=float))
        e = np.clip(np.searchsorted(self.nodes, y, side="right") - 1, 0, self.nodes.size - 2)
        h = self.nodes[e + 1] - self.nodes[e]
        xi = (y - self.nodes[e]) / h
        nw, _ = _hermite(xi, h)
        w = (nw[:, 0, None] * self.w[e] + nw[:, 1, None] * self.slope[e]
             + nw[:, 2, None] * self.w[e + 1] + nw[:, 3, None] * self.slope[e + 1])
        theta = (1 - xi)[:, None] * self.theta[e] + xi[:, None] * self.theta[e + 1]
        return w, theta


def uniform_beam(span: float, EI: float, GJ: float, mass: float, I_alpha: float,
                 x_cg: float = 0.0, *, key: str = "model.wing") -> BeamProperties:
    """Uniform beam of length ``span`` [m] (properties as in :class:`BeamProperties`).

    Parameters
    ----------
    span : float
        Beam length [m], positive.
    EI : float
        Bending stiffness [N m^2], positive.
    GJ : float
        Torsional stiffness [N m^2], positive.
    mass : float
        Mass per unit span [kg/m], positive.
    I_alpha : float
        Mass moment of inertia per unit span about the EA [kg m], at least
        ``mass * x_cg**2``.
    x_cg : float, optional
        Section c.g. offset, positive aft of the EA [m] (default 0: bending and torsion
        uncoupled).
    key : str, optional
        Config key prefix of the errors (default ``"model.wing"``).

    Returns
    -------
    BeamProperties
        Two stations, ``y = [0, span]``.

    Raises
    ------
    ConfigError
        ``span`` not a positive number (``{key}.span``), or a property rejected by
        :meth:`BeamProperties.from_stations`.

    Examples
    --------
    The Goland (1945) wing's beam (SI data, docs/ase_model.md Sec. 5; c.g. 10 % chord aft of the EA):

    >>> from ocmsweep.models.ase.beam import uniform_beam
    >>> p = uniform_beam(6.096, EI=9.77e6, GJ=0.99e6, mass=35.71, I_alpha=8.64,
    ...                  x_cg=0.1 * 1.8288)
    >>> p.y.tolist(), p.span
    ([0.0, 6.096], 6.096)
    >>> uniform_beam(-1.0, 1.0, 1.0, 1.0, 1.0)
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: model.wing.span: must be positive, got -1.0
    """
    try:
        span = float(span)
    except (TypeError, ValueError):
        raise ConfigError("must be a number [m]", key=f"{key}.span") from None
    if not np.isfinite(span) or span <= 0:
        raise ConfigError(f"must be positive, got {span!r}", key=f"{key}.span")
    return BeamProperties.from_stations([0.0, span], EI, GJ, mass, I_alpha, x_cg, key=key)


def beam_matrices(props: BeamProperties, n_elements: int = 20,
                  point_masses: tuple[PointMass, ...] = (), *,
                  key: str = "model.wing") -> BeamMatrices:
    """Assemble the clamped-free finite-element matrices with ``n_elements`` equal elements.

    Consistent mass and stiffness from the energies of the module docstring (Hermite-cubic
    bending, linear torsion, 4-point Gauss quadrature); the three root DOFs are removed
    (clamp).  ``point_masses`` are lumped at their nearest node (w, theta DOFs): mass ``m`` on
    w, ``-m x_cg`` on the w-theta coupling and ``I_cg + m x_cg^2`` on theta.

    Parameters
    ----------
    props : BeamProperties
        Spanwise properties (interpolated linearly inside each element).
    n_elements : int, optional
        Number of equal-length elements, a positive integer (default 20).
    point_masses : tuple of PointMass, optional
        Concentrated masses, each with ``mass > 0``, ``I_cg >= 0`` and
        ``0 <= y <= span`` (default none).
    key : str, optional
        Config key prefix of the errors (default ``"model.wing"``).

    Returns
    -------
    BeamMatrices
        ``M``, ``K`` of shape ``(3 n_elements, 3 n_elements)`` and the node positions.

    Raises
    ------
    ConfigError
        ``n_elements`` not a positive integer (``{key}.n_elements``), or a point mass out
        of range (``{key}.point_masses[i]``).

    Examples
    --------
    One uniform element of unit properties reproduces the textbook tip blocks
    (Przemieniecki 1968): bending stiffness ``EI/L^3 [[12, -6L], [-6L, 4L^2]]``, consistent
    mass ``m L/420 [[156, -22L], [-22L, 4L^2]]``, torsion ``GJ/L`` and ``I_alpha L/3``:

    >>> import numpy as np
    >>> from ocmsweep.models.ase.beam import beam_matrices, uniform_beam
    >>> mats = beam_matrices(uniform_beam(1.0, 1.0, 1.0, 1.0, 1.0), n_elements=1)
    >>> np.round(mats.K, 9).tolist()
    [[12.0, -6.0, 0.0], [-6.0, 4.0, 0.0], [0.0, 0.0, 1.0]]
    >>> np.round(420 * mats.M, 9).tolist()
    [[156.0, -22.0, 0.0], [-22.0, 4.0, 0.0], [0.0, 0.0, 140.0]]
    """
    n_e = int(n_elements)
    if n_e < 1 or n_e != n_elements:
        raise ConfigError(f"must be a positive integer, got {n_elements!r}",
                          key=f"{key}.n_elements")
    nodes = np.linspace(0.0, props.span, n_e + 1)
    h = np.diff(nodes)                                                  # (E,)
    gx, gw = np.polynomial.legendre.leggauss(4)
    xi = 0.5 * (gx + 1.0)                                               # (G,)
    wq = 0.5 * gw
    yq = nodes[:-1, None] + h[:, None] * xi[None, :]                    # (E, G)
    p = props.at(yq)
    hh = np.broadcast_to(h[:, None], yq.shape)
    nw, nw2 = _hermite(np.broadcast_to(xi, yq.shape), hh)               # (E, G, 4)
    nt = np.stack([1 - xi, xi], axis=-1)                                # (G, 2)
    ntd = np.array([-1.0, 1.0])[None, :] / h[:, None]                   # (E, 2)
    jw = wq[None, :] * h[:, None]                                       # (E, G)

    mww = np.einsum("eg,eg,egi,egj->eij", jw, p["mass"], nw, nw)
    mwt = -np.einsum("eg,eg,egi,gj->eij", jw, p["mass"] * p["x_cg"], nw, nt)
    mtt = np.einsum("eg,eg,gi,gj->eij", jw, p["I_alpha"], nt, nt)
    kww = np.einsum("eg,eg,egi,egj->eij", jw, p["EI"], nw2, nw2)
    ktt = np.einsum("eg,eg,ei,ej->eij", jw, p["GJ"], ntd, ntd)

    iw = np.array([0, 1, 3, 4])     # element DOFs of (w1, w1', w2, w2') in (w1, w1', t1, ...)
    it = np.array([2, 5])
    me = np.zeros((n_e, 6, 6))
    ke = np.zeros((n_e, 6, 6))
    me[:, iw[:, None], iw[None, :]] = mww
    me[:, iw[:, None], it[None, :]] = mwt
    me[:, it[:, None], iw[None, :]] = np.swapaxes(mwt, 1, 2)
    me[:, it[:, None], it[None, :]] = mtt
    ke[:, iw[:, None], iw[None, :]] = kww
    ke[:, it[:, None], it[None, :]] = ktt

    n_dof = 3 * (n_e + 1)
    dofs = 3 * np.arange(n_e)[:, None] + np.arange(6)[None, :]          # (E, 6)
    rows = np.broadcast_to(dofs[:, :, None], me.shape).ravel()
    cols = np.broadcast_to(dofs[:, None, :], me.shape).ravel()
    M = np.zeros((n_dof, n_dof))
    K = np.zeros((n_dof, n_dof))
    np.add.at(M, (rows, cols), me.ravel())
    np.add.at(K, (rows, cols), ke.ravel())
    for i, pm in enumerate(point_masses):
        if not (np.isfinite(pm.mass) and pm.mass > 0 and np.isfinite(pm.x_cg)
                and np.isfinite(pm.I_cg) and pm.I_cg >= 0 and 0 <= pm.y <= props.span):
            raise ConfigError("needs mass > 0, I_cg >= 0 and 0 <= y <= span",
                              key=f"{key}.point_masses[{i}]")
        node = int(np.argmin(np.abs(nodes - pm.y)))
        dw, dt = 3 * node, 3 * node + 2
        M[dw, dw] += pm.mass
        M[dw, dt] -= pm.mass * pm.x_cg
        M[dt, dw] -= pm.mass * pm.x_cg
        M[dt, dt] += pm.I_cg + pm.mass * pm.x_cg ** 2
    return BeamMatrices(M=M[3:, 3:], K=K[3:, 3:], nodes=nodes)


def beam_modes(props: BeamProperties, n_modes: int = 10, n_elements: int = 20,
               point_masses: tuple[PointMass, ...] = (), *,
               key: str = "model.wing") -> BeamModes:
    """The ``n_modes`` lowest coupled bending-torsion modes, mass-normalized.

    Solves the generalized eigenproblem ``K v = omega^2 M v`` of :func:`beam_matrices`
    (``v^T M v = 1``).  Each mode is signed so that its largest nodal w (or theta, for
    torsion modes, ``torsion_fraction > 0.5``) is positive.

    Parameters
    ----------
    props : BeamProperties
        Spanwise properties.
    n_modes : int, optional
        Number of modes, ``1 <= n_modes <= 3 n_elements`` (default 10).
    n_elements : int, optional
        Number of finite elements (default 20).
    point_masses : tuple of PointMass, optional
        Concentrated masses (default none).
    key : str, optional
        Config key prefix of the errors (default ``"model.wing"``).

    Returns
    -------
    BeamModes
        Frequencies [rad/s] ascending, nodal shapes and torsion fractions.

    Raises
    ------
    ConfigError
        ``n_modes`` < 1, not an integer, or more modes than finite-element DOFs
        (``{key}.n_modes``); errors of :func:`beam_matrices`.

    Examples
    --------
    Uniform cantilever with unit properties and ``x_cg = 0``: first torsion
    ``(pi/2) sqrt(GJ/(I_alpha L^2)) = 1.5708`` (linear elements converge from above),
    first bending ``1.8751^2 sqrt(EI/(m L^4)) = 3.5160`` rad/s (Euler-Bernoulli):

    >>> from ocmsweep.models.ase.beam import beam_modes, uniform_beam
    >>> modes = beam_modes(uniform_beam(1.0, 1.0, 1.0, 1.0, 1.0), n_modes=2, n_elements=10)
    >>> print(modes.frequencies.round(4), modes.torsion_fraction.round(3))
    [1.5724 3.516 ] [1. 0.]
    """
    mats = beam_matrices(props, n_elements, point_masses, key=key)
    n_dof = mats.M.shape[0]
    n = int(n_modes)
    if n < 1 or n != n_modes or n > n_dof:
        raise ConfigError(f"must be an integer between 1 and {n_dof} (3 x n_elements), "
                          f"got {n_modes!r}", key=f"{key}.n_modes")
    lam, vec = scipy.linalg.eigh(mats.K, mats.M, subset_by_index=[0, n - 1])
    full = np.zeros((3 * mats.nodes.size, n))
    full[3:] = vec
    w, slope, theta = full[0::3], full[1::3], full[2::3]
    m_nodes = mats.M.diagonal()
    ke_t = np.einsum("ik,i,ik->k", vec[2::3], m_nodes[2::3], vec[2::3])
    ke_w = np.einsum("ik,i,ik->k", vec[0::3], m_nodes[0::3], vec[0::3])
    frac = ke_t / (ke_t + ke_w)
    cols = np.arange(n)
    big = np.where(frac > 0.5, theta[np.abs(theta).argmax(0), cols],
                   w[np.abs(w).argmax(0), cols])
    sign = np.where(big < 0, -1.0, 1.0)
    return BeamModes(frequencies=np.sqrt(np.maximum(lam, 0.0)), nodes=mats.nodes,
                     w=w * sign, slope=slope * sign, theta=theta * sign,
                     torsion_fraction=frac)


def _hermite(xi, h):
    """Hermite cubic shape functions and their second y-derivatives at ``xi`` in [0, 1]."""
    xi = np.asarray(xi, dtype=float)
    h = np.broadcast_to(np.asarray(h, dtype=float), xi.shape)
    n = np.stack([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3),
                  3 * xi**2 - 2 * xi**3, h * (-xi**2 + xi**3)], axis=-1)
    n2 = np.stack([(-6 + 12 * xi) / h**2, (-4 + 6 * xi) / h,
                   (6 - 12 * xi) / h**2, (-2 + 6 * xi) / h], axis=-1)
    return n, n2
