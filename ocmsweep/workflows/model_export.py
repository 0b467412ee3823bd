"""``ocmsweep model export``: the resolved models, for MATLAB and other tools."""

from __future__ import annotations

from pathlib import Path

from ..config.spec import Config, load_config, resolve_named_models
from ..errors import ConfigError
from ..io.hdf5 import atomic_path, ensure_out_dir
from ..models.linear_model import perturb
from ..models.files import NamedModel, write_model

__all__ = ["model_export"]

_SUFFIX = {"mat": ".mat", "npz": ".npz", "h5": ".h5"}


def model_export(*, config, fmt: str = "mat", out_dir="results") -> Path:
    """Write ``<out_dir>/<name>_models.<fmt>`` with ``model_*`` and ``plant_*`` variables.

    The plant is the config's plant with its ``plant.perturbation`` applied (sweep axes are
    not applied).  ``mat`` is MATLAB v5 (``load`` reads it directly).
    """
    cfg = config if isinstance(config, Config) else load_config(config)
    if fmt not in _SUFFIX:
        raise ConfigError(f"unknown format {fmt!r}; use mat, npz or h5", key="--format")
    out = ensure_out_dir(out_dir)
    named_model, named_plant = resolve_named_models(cfg)
    plant = NamedModel(model=perturb(named_plant.model, **cfg.plant.perturbation.model_dump()),
                       state_names=named_plant.state_names, input_names=named_plant.input_names,
                       output_names=named_plant.output_names)
    path = out / f"{cfg.name}_models{_SUFFIX[fmt]}"
    with atomic_path(path) as tmp:
        tmp_fmt = tmp.with_suffix(_SUFFIX[fmt])
        write_model({"model": named_model, "plant": plant}, tmp_fmt, fmt=fmt)
        tmp_fmt.replace(tmp)
    return path
