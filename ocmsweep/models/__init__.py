"""Plant models: state-space models, built-in generators and model files.

Public: :class:`LinearModel` (with ``from_statespace`` / ``to_statespace``),
:func:`as_linear_model`, :func:`perturb`, and the generators :func:`wing` and
:func:`gtm_like` (returning a :class:`BuiltinModel`, a config's ``model`` section).
Subpackage ``ase``: the aeroservoelastic wing/aircraft models; ``files``: .mat/.npz/.h5.
"""

from .builtin import BuiltinModel, gtm_like, wing
from .linear_model import LinearModel, as_linear_model, perturb

__all__ = ["LinearModel", "as_linear_model", "perturb", "BuiltinModel", "wing", "gtm_like"]
