"""``ocm.open(path)``: the study of any result file ocmsweep wrote."""

from __future__ import annotations

from ..config.limits import MAX_CONFIG_BYTES
from ..config.spec import ConfigLoader, parse_config
from ..errors import ConfigError
from ..io.results_file import read_result
from .results import (DelayStudy, FlutterStudy, LyapunovStudy, RegionStudy, SimulationCases,
                      SimulationStudy, TransientStudy, VerifyStudy)
from .suppression import SuppressionStudy
from .tune import TuneStudy

__all__ = ["open"]

_STUDIES = {"region": RegionStudy, "delay_margin": DelayStudy, "flutter": FlutterStudy,
            "transient": TransientStudy, "flutter_suppression": SuppressionStudy,
            "tune": TuneStudy, "verify": VerifyStudy}


def open(path):                          # noqa: A001  (ocm.open, like xarray.open_dataset)
    """The study (``RegionStudy``, ``DelayStudy``, ``FlutterStudy``, ``SimulationStudy``,
    ``TransientStudy``, ``LyapunovStudy``, ``SuppressionStudy``, ``TuneStudy``,
    ``VerifyStudy``) stored in a result file that ``save()`` or the CLI wrote.

    The file is read with h5py only (numbers and UTF-8 text; nothing is unpickled or
    evaluated), every dataset's size is bounded before it is read and the stored config is
    validated again.  The study has the interface of a computed one (``to_xarray``,
    ``plot``, ``save``, ``summary``, ``to_mat``) and the same numbers.

    Parameters
    ----------
    path : str or Path
        An HDF5 result file (``region``, ``delay-margin``, ``flutter``, ``transient``,
        ``flutter-suppression`` (either file), ``tune``, ``verify``, ``simulate``; a
        ``simulate`` file with several cases gives a :class:`SimulationCases`).

    Returns
    -------
    Study
        ``config`` is ``None`` for a region, delay, flutter, transient, tune or
        flutter-suppression file whose stored config no longer validates (e.g. its model
        file moved); the numbers are still the file's.

    Raises
    ------
    ConfigError
        Key ``path``: not a file, not HDF5, not an ocmsweep result of a readable kind,
        damaged, or (simulation) a stored config that does not validate.

    Examples
    --------
    >>> import tempfile, pathlib, ocmsweep as ocm
    >>> r = ocm.region(([[-1.0]], [[1.0]], [[1.0]]), nu_x=[0.1, 1.0])
    >>> back = ocm.open(r.save(pathlib.Path(tempfile.mkdtemp()) / "r.h5"))
    >>> type(back).__name__, repr(back) == repr(r)
    ('RegionStudy', True)
    """
    stored = read_result(path)
    cfg = _config(stored.config_yaml, path, required=stored.kind == "simulation")
    if stored.study == "lyapunov" and stored.kind == "region":
        return LyapunovStudy(config=cfg, result=stored.result)
    if stored.kind in _STUDIES:
        return _STUDIES[stored.kind](config=cfg, result=stored.result)
    from ..sweeps.simulation import resolve_cases
    runs = {r.name: r for r in resolve_cases(cfg)}
    missing = [n for n in stored.result if n not in runs]
    if missing:
        raise ConfigError(f"{path}: case {missing[0]!r} is not in the stored config",
                          key="path")
    order = list(stored.result)
    if len(order) == 1:
        return SimulationStudy(config=cfg, run=runs[order[0]], result=stored.result[order[0]])
    return SimulationCases(config=cfg, runs=[runs[n] for n in order],
                           results=[stored.result[n] for n in order])


def _config(text: str, path, *, required: bool):
    """The stored config, validated again (None when it does not validate and not
    ``required``)."""
    import yaml

    try:
        if len(text.encode("utf-8")) > MAX_CONFIG_BYTES:
            raise ConfigError("the stored config is larger than the config limit", key="path")
        data = yaml.load(text, Loader=ConfigLoader)   # safe loader: plain data only
        if not isinstance(data, dict):
            raise ConfigError("the stored config is not a mapping", key="path")
        return parse_config(data)
    except (ConfigError, yaml.YAMLError) as exc:
        if not required:
            return None
        raise ConfigError(f"{path}: the stored config does not validate ({exc})",
                          key="path") from None

