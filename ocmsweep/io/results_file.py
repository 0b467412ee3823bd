"""Read a result file ocmsweep wrote back into its result (h5py only, bounded, validated).

:func:`read_result` checks that the file is HDF5 with a known ``kind`` attribute, reads the
declared variables (:func:`~ocmsweep.io.variables.read_data`: numbers and UTF-8 text only,
every dataset's size bounded before it is read) and rebuilds the sweep result with the
``*_from_data`` functions of :mod:`ocmsweep.io.declarations`.  Nothing is unpickled or
evaluated; a foreign or damaged file is one :class:`~ocmsweep.errors.ConfigError` line.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from .declarations import (case_from_data, delay_from_data, flutter_from_data, region_from_data,
                           transient_from_data, verify_from_data)
from .declarations_tune import tune_from_data
from .variables import MAX_READ_ELEMENTS, read_data

__all__ = ["StoredResult", "read_result", "READABLE_KINDS", "MAX_CASES"]

#: Result kinds :func:`read_result` rebuilds.
READABLE_KINDS = ("region", "delay_margin", "flutter", "simulation", "transient",
                  "flutter_suppression", "tune", "verify")

#: Largest number of simulation cases read from one file.
MAX_CASES = 10_000


@dataclass(frozen=True)
class StoredResult:
    """What a result file holds.

    Attributes
    ----------
    kind : str
        ``region``, ``delay_margin``, ``flutter``, ``simulation``, ``transient``,
        ``flutter_suppression``, ``tune`` or ``verify``.
    name : str
        The study's name.
    config_yaml : str
        The resolved config the file was computed from.
    result : object
        ``RegionResult``, ``DelayResult``, a flutter result, ``TransientResult``,
        ``SuppressionResult``, ``TuneResult``, ``VerifyResult``, or for ``simulation`` a dict
        case name → ``SimulationResult`` (file order).
    study : str
        The file's ``study`` attribute (``lyapunov``: a Lyapunov study), else ``""``.
    """

    kind: str
    name: str
    config_yaml: str
    result: object
    study: str = ""


def read_result(path, *, max_elements: int = MAX_READ_ELEMENTS) -> StoredResult:
    """Read the result file ``path`` (see the module docstring).

    Parameters
    ----------
    path : str or Path
        An HDF5 file written by ``ocmsweep`` (``save()`` or the CLI).
    max_elements : int
        Largest dataset read (elements).

    Returns
    -------
    StoredResult

    Raises
    ------
    ConfigError
        Key ``path``: no such file, not HDF5, not an ocmsweep result of a readable kind, or
        damaged (a variable missing or of the wrong shape).

    Examples
    --------
    >>> import tempfile, pathlib, ocmsweep as ocm
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "r.h5"
    >>> _ = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0]).save(p)
    >>> stored = read_result(p)
    >>> stored.kind, stored.result.scenarios[0].nu_diagonal_stable.tolist()
    ('region', [[0.0, inf]])
    >>> _ = (p.parent / "x.h5").write_bytes(b"not hdf5")
    >>> read_result(p.parent / "x.h5")            # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ocmsweep.errors.ConfigError: path: .../x.h5 is not an HDF5 file
    """
    import h5py

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file", key="path")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise ConfigError(f"{path} is not an HDF5 file", key="path") from None
    with f:
        kind = f.attrs.get("kind")
        kind = kind.decode("utf-8", "replace") if isinstance(kind, bytes) else kind
        if not isinstance(kind, str) or kind not in READABLE_KINDS:
            what = ("has no 'kind' attribute: not a result file ocmsweep wrote"
                    if kind is None else f"holds a result of kind {str(kind)[:40]!r}")
            raise ConfigError(f"{path} {what}; ocm.open reads the kinds "
                              f"{', '.join(READABLE_KINDS)}", key="path")
        try:
            data = read_data(f, path=path, max_elements=max_elements)
            name, text = str(data.attrs["name"]), str(data.attrs["config_yaml"])
            if kind == "region":
                result = region_from_data(data)
            elif kind == "delay_margin":
                result = delay_from_data(data)
            elif kind == "flutter":
                result = flutter_from_data(data)
            elif kind == "transient":
                result = transient_from_data(data)
            elif kind == "flutter_suppression":
                from .suppression import suppression_from_data
                result = suppression_from_data(data)
            elif kind == "tune":
                result = tune_from_data(data)
            elif kind == "verify":
                result = verify_from_data(data)
            else:
                cases = f["cases"]
                if len(cases) > MAX_CASES:
                    raise ConfigError(f"{path}: more than {MAX_CASES} cases", key="path")
                result = {}
                for case in [str(c) for c in data["case"]]:
                    result[case] = case_from_data(read_data(cases[case], path=path,
                                                            max_elements=max_elements))
        except ConfigError:
            raise
        except (KeyError, ValueError, IndexError, TypeError) as exc:
            why = f"missing {exc}" if isinstance(exc, KeyError) else str(exc).splitlines()[0]
            raise ConfigError(f"{path} is damaged or not a complete {kind} result ({why[:200]})",
                              key="path") from None
    return StoredResult(kind, name, text, result, str(data.attrs.get("study", "")))
