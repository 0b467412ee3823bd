"""Configuration: YAML → validated pydantic schema → resolved problem (models, weights, axes)."""

from .spec import Config, config_to_yaml, load_config, parse_config

__all__ = ["Config", "load_config", "parse_config", "config_to_yaml"]
