"""The survey settings: one schema holds every default, and every config goes through it."""

import copy
from pathlib import Path

import pytest
import yaml

from phasemod.config import ConfigError, defaults, schema, settings

REPO = Path(__file__).resolve().parents[2]


def _leaves(node, prefix=""):
    for key, sub in node.get("properties", {}).items():
        if sub.get("type") == "object" and "properties" in sub:
            yield from _leaves(sub, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", sub


def test_every_setting_has_a_description_and_every_survey_setting_a_default():
    for name, node in _leaves(schema()):
        assert node.get("description"), f"{name} has no description"
        if name not in ("targets", "results"):  # the workflow's own inputs (config/config.yaml)
            assert "default" in node, f"{name} has no default"


def test_the_defaults_satisfy_the_schema_and_fill_every_section():
    full = settings({})
    for name, _ in _leaves(schema()):
        if name.split(".")[0] in ("targets", "results", "validation"):
            continue
        value = full
        for part in name.split("."):
            assert part in value, f"{name} not filled in"
            value = value[part]


def test_the_papers_settings_are_the_defaults():
    # Murphy et al. (2016) Sect 2.2.1: modes in 5-44 c/d, 10-d segments; Sect 3.1: m1 = 1.8 Msun.
    d = defaults()
    assert (d["frequencies"]["fmin"], d["frequencies"]["fmax"]) == (5.0, 44.0)
    assert d["timedelays"]["segment_length"] == 10.0
    assert d["m1"] == 1.8


def test_a_partial_section_keeps_the_other_defaults_and_the_input_is_untouched():
    given = {"detect": {"snr_threshold": 5.0}, "simulate": {"defaults": {"noise_mmag": 0.5}}}
    before = copy.deepcopy(given)
    full = settings(given)
    assert full["detect"]["snr_threshold"] == 5.0
    assert full["detect"]["max_peaks"] == defaults("detect")["max_peaks"]
    assert full["simulate"]["defaults"] == {**defaults("simulate")["defaults"], "noise_mmag": 0.5}
    assert given == before


@pytest.mark.parametrize("bad, where", [
    ({"detect": {"snr": 4.0}}, "detect"),                  # a misspelt key
    ({"fit": {"n_chains": 1}}, "fit.n_chains"),            # out of range
    ({"timedelays": {"segment_length": "10"}}, "timedelays.segment_length"),  # wrong type
    ({"fit": {"pb2": "maybe"}}, "fit.pb2"),
])
def test_a_bad_setting_is_a_clear_error_naming_it(bad, where):
    with pytest.raises(ConfigError, match=where.replace(".", r"\.")):
        settings(bad)


def test_the_shipped_config_files_are_valid():
    base = yaml.safe_load((REPO / "config" / "config.yaml").read_text())
    assert settings(base)["targets"] == "config/targets.csv"
    validation = yaml.safe_load((REPO / "config" / "validation.yaml").read_text())
    full = settings({**base, **validation})
    assert full["injections"]["per_target"] == 0 and full["validation"]["report"] == "docs/validation.md"


def test_config_docs_are_up_to_date():
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_config_docs", REPO / "docs" / "make_config_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert (REPO / "docs" / "config.md").read_text() == module.render(), "run python docs/make_config_docs.py"
