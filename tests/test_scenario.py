"""The scenario schema: every field documented, unknown keys and bad values rejected."""

import dataclasses
import re

import pytest

from drake_wbgrasp.grasp import opposition
from drake_wbgrasp.scenario import objects
from drake_wbgrasp.scenario import schema as scenario_module
from drake_wbgrasp.scenario.names import EXPERIMENTS
from drake_wbgrasp.scenario.schema import Scenario, load_scenario, scenario_to_yaml

OUR_SCHEMAS = [
    *objects.SHAPES.values(),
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
        load_scenario(text="object: !Cylinder {radius: 0.04, colour: red}")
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
        load_scenario(text="object: {radius: big}")
    assert "radius" in str(info.value)


@pytest.mark.parametrize("text, field", [
    ("object: {radius: 0}", "object.radius"),
    ("object: !Cylinder {length: -1}", "object.length"),
    ("object: !Box {size: [0.06, 0, 0.2]}", "object.size[1]"),
    ("plant_config: {time_step: 0}", "plant_config.time_step"),
    ("experiment: {trials: 0}", "experiment.trials"),
    ("experiment: {probes: -2}", "experiment.probes"),
    ("experiment: {probes: 10, switch_probe: 11}", "experiment.switch_probe"),
    ("controller: {step_size: -0.1}", "controller.step_size"),
    ("controller: {stall_share: 1.5}", "controller.stall_share"),
    ("controller: {stall_share: -0.1}", "controller.stall_share"),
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
        load_scenario(text="object: {radius: [")


def test_a_switch_probe_no_layer_gives_is_half_the_probes():
    """Half the probes (20 of the default 40) unless a layer sets it."""
    assert load_scenario().experiment.switch_probe == 20
    assert load_scenario(text="experiment: {probes: 12}").experiment.switch_probe == 6
    assert load_scenario(text="experiment: {probes: 1}").experiment.switch_probe == 1
    dut = load_scenario(text="experiment: {probes: 12, switch_probe: 9}")
    assert dut.experiment.switch_probe == 9


def test_the_switch_probe_is_checked_only_where_proximal_distal_runs():
    """A switch probe past the probes is refused only for proximal-distal."""
    text = "experiment: {probes: 3, switch_probe: 4}"
    with pytest.raises(ValueError, match=r"experiment\.switch_probe"):
        load_scenario(text=text)
    with pytest.raises(ValueError, match=r"experiment\.switch_probe"):
        load_scenario(text=text, experiments=["palmar", "proximal-distal"])
    dut = load_scenario(text=text, experiments=["palmar", "thumb-fingers"])
    assert dut.experiment.switch_probe == 4


def test_a_negative_seed_is_rejected():
    """The seed seeds numpy's generator with (seed, trial): it must be >= 0."""
    with pytest.raises(ValueError, match=r"^seed: -1: "):
        load_scenario(text="seed: -1")


@pytest.mark.parametrize("name", sorted(scenario_module.named_scenarios()))
def test_every_named_scenario_loads_and_checks_against_the_robot(name):
    """Each shipped scenario loads, passes validation and builds every experiment's
    diagram (a scenario with schedules of its own: theirs, their stage counts
    checked against the robot's tree); `paper` is the defaults."""
    from drake_wbgrasp.experiments.simulation import TrialRunners
    from drake_wbgrasp.trial.diagram import check_schedules

    dut = scenario_module.validate_scenario(
        scenario_module.scenario_from_layers([scenario_module.named_scenario(name)]))
    own = [schedule.name for schedule in dut.schedules]
    TrialRunners().check(dut, own or EXPERIMENTS)
    check_schedules(dut)
    if name == "paper":
        assert scenario_to_yaml(dut) == scenario_to_yaml(Scenario())


def test_layers_apply_in_order_and_shortcuts_are_named_by_their_option():
    """A file, then text, then a shortcut; an error in a shortcut names the option."""
    from drake_wbgrasp.scenario.yaml_layers import YamlLayer, name_by_option, option_layer

    layers = [YamlLayer(label="--scenario-text", option="--scenario-text",
                        text="seed: 3\nexperiment: {trials: 7}"),
              option_layer("--trials", "experiment.trials", "2"),
              option_layer("--radius", "object.radius", "3e-2")]
    dut = scenario_module.scenario_from_layers(layers)
    assert (dut.seed, dut.experiment.trials, dut.object.radius) == (3, 2, 0.03)
    with pytest.raises(ValueError) as info:
        scenario_module.scenario_from_layers([option_layer("--trials", "experiment.trials",
                                                           "many")])
    assert info.value.line() == "error: --trials: many: a whole number"
    zero = [option_layer("--trials", "experiment.trials", "0")]
    with pytest.raises(ValueError) as info:
        scenario_module.validate_scenario(scenario_module.scenario_from_layers(zero))
    assert name_by_option(info.value, zero).line() == (
        "error: --trials: 0: must be an integer >= 1")
    # A shortcut's text cannot add keys: it is one plain word or a quoted string.
    with pytest.raises(ValueError) as info:
        scenario_module.scenario_from_layers(
            [option_layer("--radius", "object.radius", "0.04, length: 9")])
    assert info.value.line().startswith("error: --radius: 0.04, length: 9: a number")


def test_the_old_cylinder_key_is_read_as_a_tagged_cylinder():
    """`cylinder: {...}` loads as `object: !Cylinder {...}` (keeping the earlier
    layers' cylinder fields), writes back as `object:`, and refuses to share a
    layer with `object:`."""
    dut = load_scenario(text="cylinder: {radius: 0.05}")
    assert dut.object == objects.Cylinder(radius=0.05)
    assert "object:" in scenario_to_yaml(dut) and "cylinder:" not in scenario_to_yaml(dut)
    layers = [scenario_module.YamlLayer(label="a", option="--scenario-text",
                                        text="object: {length: 0.5}"),
              scenario_module.YamlLayer(label="b", option="--scenario-text",
                                        text="cylinder: {radius: 0.03}")]
    both = scenario_module.scenario_from_layers(layers)
    assert (both.object.radius, both.object.length) == (0.03, 0.5)
    with pytest.raises(ValueError, match="give the object once"):
        load_scenario(text="cylinder: {radius: 0.05}\nobject: !Sphere {}")
