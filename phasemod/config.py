"""The survey settings: every default in one place (``config_schema.yaml`` beside this module).

The workflow's config (``config/config.yaml`` plus ``--config`` overrides) and
the library's stage functions both go through :func:`settings`, which fills
in every setting the caller left out from the schema's defaults and checks
the result against the schema.  Nothing else in phasemod, the rules or the
scripts carries a default of its own for a survey setting.

Examples
--------
>>> from phasemod.config import settings
>>> cfg = settings({"detect": {"snr_threshold": 5.0}})
>>> cfg["detect"]["snr_threshold"], cfg["detect"]["max_peaks"], cfg["m1"]
(5.0, 3, 1.8)
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Mapping
from pathlib import Path

import jsonschema
import yaml

SCHEMA_PATH = Path(__file__).with_name("config_schema.yaml")

__all__ = ["SCHEMA_PATH", "ConfigError", "schema", "defaults", "settings"]


class ConfigError(ValueError):
    """A survey setting that the schema does not allow (unknown key, wrong type or range)."""


@functools.cache
def _schema() -> dict:
    # libyaml's loader where PyYAML has it: the same dict, 0.07 -> 0.007 CPU s, paid by every workflow job
    return yaml.load(SCHEMA_PATH.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


def schema() -> dict:
    """The JSON schema of the survey settings (a copy)."""
    return copy.deepcopy(_schema())


def _fill(value: dict, node: dict) -> dict:
    for key, sub in node.get("properties", {}).items():
        if key not in value and "default" in sub:
            value[key] = copy.deepcopy(sub["default"])
        if isinstance(value.get(key), dict) and "properties" in sub:
            _fill(value[key], sub)
    return value


def _plain(value):
    """Nested mappings (Snakemake's config, OrderedDicts) as plain dicts, deep-copied."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return copy.deepcopy(value)


def defaults(section: str | None = None) -> dict:
    """Every default setting, or those of one section (e.g. ``"detect"``)."""
    full = _fill({}, _schema())
    return full if section is None else full[section]


def settings(config: Mapping | None = None) -> dict:
    """``config`` with every missing setting filled in from the schema, validated.

    Parameters
    ----------
    config : mapping, optional
        Any subset of the settings (nested by section, as in ``config/config.yaml``).

    Returns
    -------
    dict
        A new, complete settings dict; ``config`` itself is not changed.

    Raises
    ------
    ConfigError
        An unknown key, or a value of the wrong type or out of range, with its path.
    """
    full = _fill(_plain(config or {}), _schema())
    errors = sorted(jsonschema.Draft202012Validator(_schema()).iter_errors(full), key=lambda e: list(e.path))
    if errors:
        lines = [f"{'.'.join(map(str, e.path)) or '(top level)'}: {e.message}" for e in errors]
        raise ConfigError("invalid phasemod settings:\n  " + "\n  ".join(lines))
    return full
