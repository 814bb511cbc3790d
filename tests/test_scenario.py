"""The scenario schema: every field documented, unknown keys and bad values rejected."""

import dataclasses
import re

import pytest

from drake_wbgrasp import opposition
from drake_wbgrasp import scenario as scenario_module
from drake_wbgrasp.scenario import Scenario, load_scenario, scenario_to_yaml

OUR_SCHEMAS = [
    scenario_module.CylinderConfig,
    scenario_module.RobotStartConfig,
    scenario_module.ControllerConfig,
    scenario_module.ExperimentConfig,
    scenario_module.Scenario,
    opposition.VirtualFinger,
    opposition.OppositionSpace,
]


@pytest.mark.parametrize("schema", OUR_SCHEMAS, ids=lambda s: s.__name__)
def test_every_field_is_documented(schema):
    """Each field appears in its class docstring's Attributes section with a description."""
    doc = schema.__doc__ or ""
    assert "Attributes:" in doc
    attributes = doc.split("Attributes:", 1)[1]
    for field in dataclasses.fields(schema):
        match = re.search(rf"^\s+{field.name}: (\S.*)$", attributes, re.MULTILINE)
        assert match, f"{schema.__name__}.{field.name} is not documented"


def test_defaults_round_trip_through_yaml():
    """The resolved scenario dumps to YAML and loads back equal."""
    dut = Scenario()
    text = scenario_to_yaml(dut)
    again = load_scenario(text=text)
    assert scenario_to_yaml(again) == text


def test_unknown_key_is_rejected_with_its_name():
    """An unknown key fails with a one-line message naming it."""
    with pytest.raises(ValueError) as info:
        load_scenario(text="cylinder: {radius: 0.04, colour: red}")
    message = str(info.value)
    assert "colour" in message and "\n" not in message


def test_unknown_key_in_file_is_rejected(tmp_path):
    """A scenario file with an unknown top-level key is rejected, naming file and key."""
    path = tmp_path / "bad.yaml"
    path.write_text("seed: 3\nsneed: 4\n")
    with pytest.raises(ValueError) as info:
        load_scenario(filename=str(path))
    assert "sneed" in str(info.value) and str(path) in str(info.value)


def test_wrong_type_is_rejected():
    """A string where a number belongs is rejected."""
    with pytest.raises(ValueError) as info:
        load_scenario(text="cylinder: {radius: big}")
    assert "radius" in str(info.value)


@pytest.mark.parametrize("text, field", [
    ("cylinder: {radius: 0}", "cylinder.radius"),
    ("cylinder: {length: -1}", "cylinder.length"),
    ("plant_config: {time_step: 0}", "plant_config.time_step"),
    ("experiment: {trials: 0}", "experiment.trials"),
    ("experiment: {probes: -2}", "experiment.probes"),
    ("experiment: {probes: 10, switch_probe: 11}", "experiment.switch_probe"),
    ("controller: {step_size: -0.1}", "controller.step_size"),
])
def test_bad_values_name_the_field(text, field):
    """Zero or negative sizes and an out-of-range switch probe are named in the error."""
    with pytest.raises(ValueError) as info:
        load_scenario(text=text)
    assert str(info.value).startswith(field)


def test_missing_file_is_a_value_error():
    """A scenario file that does not exist gives a one-line ValueError."""
    with pytest.raises(ValueError) as info:
        load_scenario(filename="/nonexistent/scenario.yaml")
    assert "/nonexistent/scenario.yaml" in str(info.value)


def test_yaml_that_does_not_parse():
    """Broken YAML is a ValueError, not a crash."""
    with pytest.raises(ValueError):
        load_scenario(text="cylinder: {radius: [")
