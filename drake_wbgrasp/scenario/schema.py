"""The scenario: one typed, keyword-only schema for everything a run needs.

Loaded with `pydrake.common.yaml.yaml_load_typed` in layers (the defaults, a
named scenario of the shipped scenarios.yaml, a file, inline text, then the
command line's shortcuts), which rejects unknown keys, and checked once by
`validate_scenario`. Each class lists its fields under `Attributes:` with
meaning and units; a test checks that every field is documented there.
"""


import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed
from pydrake.multibody.plant import MultibodyPlantConfig

from drake_wbgrasp.grasp.opposition import OppositionSpace, default_opposition_spaces
from drake_wbgrasp.scenario import objects, tagged_yaml
from drake_wbgrasp.scenario.controller_config import ControllerConfig
from drake_wbgrasp.scenario.errors import InputError
from drake_wbgrasp.scenario.names import EXPERIMENTS, SWITCHING_EXPERIMENT
from drake_wbgrasp.scenario.robot import HandArm, RobotConfig, validate_robot
from drake_wbgrasp.scenario.schedules import Schedule, validate_schedules
from drake_wbgrasp.scenario.world import Hydroelastic, WorldConfig, validate_world, world_tag
from drake_wbgrasp.scenario.yaml_layers import YamlLayer, load_layers


def _default_plant_config() -> MultibodyPlantConfig:
    # [ours] SAP, for PD-controlled actuators and coupler constraints; a
    # near-rigid threshold of 0 keeps penetration low; 10 ms, one plant step
    # per controller tick (docs/tuning.md has the measurements).
    return MultibodyPlantConfig(
        time_step=0.010,
        discrete_contact_approximation="sap",
        contact_model="hydroelastic_with_fallback",
        sap_near_rigid_threshold=0.0,
    )


@dataclass(kw_only=True)
class RobotStartConfig:
    """The random initial condition of a trial (paper section 5: "the hand in a
    random orientation above" the object).

    The palm's seat point (where the two palm pads would meet the object,
    `trial.palm_seat_point`) is placed above the object's top, palm facing
    down (`trial.start_palm_pose`, docs/objects.md); then these random terms
    are drawn from the trial's own generator (scenario seed, trial index),
    uniformly.

    Attributes:
        yaw_deg_range: range of the hand's yaw about the vertical, degrees,
            measured from "fingers across the object's axis" (its frame's
            z); [-90, 90) covers every relative orientation of a cylinder,
            it being symmetric.
        tilt_deg_max: largest tilt of the palm about each horizontal axis,
            degrees.
        offset_along_axis_max: largest offset of the palm along the
            object's axis, m.
        offset_across_axis_max: largest horizontal offset across the axis, m.
        clearance: height of the palm's seat point above the object's top
            at the start, m (a start whose tilt or offset still puts
            robot geometry inside the object is raised along the palm's
            normal until clear: `trial.START_MARGIN`; trials.csv records it
            as start_raise_m).
    """

    yaw_deg_range: list[float] = field(default_factory=lambda: [-90.0, 90.0])
    tilt_deg_max: float = 10.0
    offset_along_axis_max: float = 0.02
    offset_across_axis_max: float = 0.01
    clearance: float = 0.015


@dataclass(kw_only=True)
class ExperimentConfig:
    """The shape of an experiment (paper section 5).

    Attributes:
        trials: number of trials, each from its own random start.
        probes: number of probes (regrasps) per trial.
        switch_probe: in the proximal-distal experiment, the last probe of
            the palmar stage; thumb-fingers runs from switch_probe + 1.
    """

    trials: int = 40
    probes: int = 40
    switch_probe: int = 20


@dataclass(kw_only=True)
class HoldTestConfig:
    """The physical hold test after a trial's last probe (`hold_test`): the
    object set free, the hand keeping its last command plus a squeeze, and
    the object's weight applied along each axis of its frame in turn.

    Attributes:
        enabled: whether a run performs the hold test after each trial.
        mass_kg: the object's mass, kg; its weight (mass times the plant's
            gravity, 9.81 m/s^2) is the load of each direction's hold.
        squeeze_rad: added to the last command of each closing hand joint,
            along its closing direction (`scene.CLOSING_DIRECTION`), rad;
            the arm and the other hand joints keep their last command.
        settle_s: time the hand squeezes with the object held still before
            it is set free, s.
        duration_s: how long each direction's hold lasts, s.
        max_translation_m: a direction holds if the object's centre moves
            less than this from where it was set free, m.
        max_rotation_deg: ... and the object turns less than this, degrees.
        ramp_rate_n_per_s: the slip test's load grows from 0 at this rate,
            N/s, until the object slips (the thresholds above) or the load
            reaches max_force_n.
        max_force_n: the slip test's largest load, N: a direction that
            resists it reports it as its slip force.
        max_penetration_m: a hold test whose robot geometry reaches deeper
            into the object than this fails, m (deeper than a trial's
            max_penetration: the squeeze and the load press the soft pads
            in further than a light touch does).
    """

    enabled: bool = False
    mass_kg: float = 0.5
    squeeze_rad: float = 0.1
    settle_s: float = 0.2
    duration_s: float = 1.0
    max_translation_m: float = 0.005
    max_rotation_deg: float = 5.0
    # [ours] A faster ramp reads a higher slip force (see hold_test.py);
    # 20 N/s up to 40 N (8 weights) keeps each ramp within 2 s of sim.
    ramp_rate_n_per_s: float = 20.0
    max_force_n: float = 40.0
    # [ours] The trials' 3 mm plus the sink of a 5 MPa pad under the
    # squeeze's few newtons (about 1-2 mm, measured on final grasps).
    max_penetration_m: float = 0.005


@dataclass(kw_only=True)
class Scenario:
    """Everything one run needs.

    Attributes:
        seed: the only source of randomness; trial i draws from a generator
            seeded with (seed, i).
        world: the world the trials happen in, by its YAML tag
            (`scenario.world`): !Hydroelastic, Drake's physics (the
            default), or !Kinematic, the paper's own setting (the mechanism
            set by guarded motions, contact by signed distance).
        plant_config: Drake's MultibodyPlantConfig (time step, SAP, contact
            model).
        robot: the robot, by its YAML tag (`scenario.robot`): !HandArm,
            the paper's hand on its arm (the default; its model is
            model_url), or !UpperBody, a torso with a chest and two
            hand-arms (paper section 6).
        model_url: the hand-arm model, a package:// URL or a file path.
        object: the object, one shape of `objects` by its YAML tag:
            !Cylinder (the paper's 4 cm cylinder, the default), !Box,
            !Sphere, !Capsule or !Mesh (docs/objects.md). The old key
            `cylinder:` is read as `object: !Cylinder`.
        robot_start: the random initial condition.
        controller: the grasp controller's parameters.
        opposition_spaces: the opposition spaces the sequencer may activate,
            in proximal-to-distal order (the paper's palmar and
            thumb-fingers by default).
        experiment: trials, probes and the switch probe.
        max_penetration: a trial whose penetration exceeds this fails, m
            (the logger's watch: how deep the robot's boxes reach into the
            object, exactly for every primitive and sampled on a mesh's own
            triangles: `object_geometry`, docs/objects.md).
        metric_regions: the tactile regions whose contacts make the
            "all contacts" net force and moment the paper plots: by default
            the contacts of the paper's Fig. 2 (the two palm pads, the thumb
            tip and the fingertips). The logger also records the same over
            every region in touch (columns *_all).
        hold_test: the physical hold test after the last probe.
        schedules: experiments of the scenario's own beyond the paper's
            three (`scenario.schedules`): each names its opposition spaces
            and switch probes; the stages' order comes from the robot's
            kinematic tree. Empty by default.
    """

    seed: int = 0
    world: WorldConfig = field(default_factory=Hydroelastic)
    plant_config: MultibodyPlantConfig = field(default_factory=_default_plant_config)
    robot: RobotConfig = field(default_factory=HandArm)
    model_url: str = "package://drake_wbgrasp/sdf/hand_arm.sdf"
    object: objects.ObjectConfig = field(default_factory=objects.Cylinder)
    robot_start: RobotStartConfig = field(default_factory=RobotStartConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    opposition_spaces: list[OppositionSpace] = field(
        default_factory=default_opposition_spaces)
    experiment: ExperimentConfig = field(default_factory=ExperimentConfig)
    max_penetration: float = 0.003
    metric_regions: list[str] = field(default_factory=lambda: [
        "palm_thumb_base", "palm_finger_base", "thumb_distal", "index_distal",
        "middle_distal", "ring_distal", "little_distal"])
    hold_test: HoldTestConfig = field(default_factory=HoldTestConfig)
    schedules: list[Schedule] = field(default_factory=list)


def _check_positive(path: str, value) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not (
            math.isfinite(value) and value > 0):
        raise InputError(path, repr(value), "must be a positive number")


def _check_non_negative(path: str, value) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not (
            math.isfinite(value) and value >= 0):
        raise InputError(path, repr(value), "must be a number >= 0")


def _is_whole(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


#: Controller fields for which 0 is meaningful (no margin, no ramp, no fast
#: return); every other controller field must be positive.
_CONTROLLER_ZERO_ALLOWED = ("joint_limit_margin", "finger_return_ramp_time",
                            "finger_open_ramp_time", "finger_open_margin",
                            "finger_return_clearance", "max_reacquire",
                            "step_size")
#: Controller fields checked by their own rule below.
_CONTROLLER_OWN_RULE = ("moment_length", "max_reacquire", "backtrack_shrink",
                        "min_step_scale", "assume_convex", "stall_share")


def validate_scenario(scenario: Scenario, *,
                      experiments: Sequence[str] = EXPERIMENTS) -> Scenario:
    """Checks the values the schema's types cannot.

    Args:
        scenario: the scenario to check.
        experiments: the experiments it will run; the switch probe is
            checked only where proximal-distal, the experiment that
            switches, is among them.

    Returns:
        The scenario.

    Raises:
        InputError: a one-line ValueError naming the field, the value and
            what is allowed.
    """
    objects.validate_object(scenario.object)
    validate_world(scenario.world)
    validate_robot(scenario.robot)
    _check_positive("plant_config.time_step", scenario.plant_config.time_step)
    controller = scenario.controller
    for f in dataclasses.fields(ControllerConfig):
        if f.name in _CONTROLLER_OWN_RULE:
            continue
        check = _check_non_negative if f.name in _CONTROLLER_ZERO_ALLOWED else _check_positive
        check(f"controller.{f.name}", getattr(controller, f.name))
    if not isinstance(controller.assume_convex, bool):
        raise InputError("controller.assume_convex", repr(controller.assume_convex),
                         "must be true or false")
    if controller.moment_length is not None:
        _check_positive("controller.moment_length", controller.moment_length)
    if not _is_whole(controller.max_reacquire) or controller.max_reacquire < 0:
        raise InputError("controller.max_reacquire", repr(controller.max_reacquire),
                         "must be an integer >= 0")
    for name, bound, within in (("backtrack_shrink", "< 1", lambda v: v < 1.0),
                                ("min_step_scale", "<= 1", lambda v: v <= 1.0)):
        value = getattr(controller, name)
        _check_positive(f"controller.{name}", value)
        if not within(value):
            raise InputError(f"controller.{name}", repr(value), f"must be > 0 and {bound}")
    _check_non_negative("controller.stall_share", controller.stall_share)
    if not controller.stall_share <= 1.0:
        raise InputError("controller.stall_share", repr(controller.stall_share),
                         "must be >= 0 and <= 1")
    if not _is_whole(scenario.seed) or scenario.seed < 0:
        raise InputError("seed", repr(scenario.seed), "must be an integer >= 0")
    e = scenario.experiment
    for name in ("trials", "probes"):
        value = getattr(e, name)
        if not _is_whole(value) or value < 1:
            raise InputError(f"experiment.{name}", repr(value), "must be an integer >= 1")
    if SWITCHING_EXPERIMENT in experiments and not (
            _is_whole(e.switch_probe) and 1 <= e.switch_probe <= e.probes):
        raise InputError(
            "experiment.switch_probe", repr(e.switch_probe),
            f"must be in 1..{e.probes} (the probes; {SWITCHING_EXPERIMENT} switches "
            "after it)")
    if len(scenario.opposition_spaces) < 1:
        raise InputError("opposition_spaces", "[]", "at least one opposition space is needed")
    _check_positive("max_penetration", scenario.max_penetration)
    if scenario.schedules:
        validate_schedules(scenario.schedules,
                           [space.name for space in scenario.opposition_spaces],
                           e.probes, (*EXPERIMENTS, "convergence"))
    hold = scenario.hold_test
    if not isinstance(hold.enabled, bool):
        raise ValueError(f"hold_test.enabled: {hold.enabled!r}: must be true or false")
    for f in dataclasses.fields(HoldTestConfig)[1:]:  # after enabled; 0 squeeze or settling
        check = _check_non_negative if f.name in ("squeeze_rad", "settle_s") else _check_positive
        check(f"hold_test.{f.name}", getattr(hold, f.name))
    return scenario


# --- Loading. ----------------------------------------------------------------------

#: The named scenarios shipped with the package (`--scenario-name NAME`).
NAMED_SCENARIOS_FILE = Path(__file__).with_name("scenarios.yaml")


def named_scenarios() -> dict:
    """name -> the named scenario's YAML mapping, from NAMED_SCENARIOS_FILE."""
    with open(NAMED_SCENARIOS_FILE, encoding="utf-8") as stream:
        return tagged_yaml.load(stream) or {}


def named_scenario(name: str) -> YamlLayer:
    """The named scenario `name` as a layer.

    Raises:
        InputError: `name` is not one of the shipped scenarios.
    """
    scenarios = named_scenarios()
    if name not in scenarios:
        raise InputError("--scenario-name", name, f"one of {', '.join(scenarios)}")
    text = tagged_yaml.dump(scenarios[name] or {})
    return YamlLayer(label=f"{NAMED_SCENARIOS_FILE.name} [{name}]",
                     option="--scenario-name", text=text)


def _sets_switch_probe(layer: YamlLayer) -> bool:
    if layer.field is not None:
        return layer.field == "experiment.switch_probe"
    tree = layer.tree()
    experiment = tree.get("experiment") if isinstance(tree, dict) else None
    return isinstance(experiment, dict) and "switch_probe" in experiment


def object_layer(layer: YamlLayer, scenario: Scenario) -> YamlLayer:
    """The layer as the schema reads it: its old `cylinder:` key becomes
    `object: !Cylinder`, and an untagged `object:` mapping takes the tag of
    the shape the layers before it chose (`object: {radius: 0.05}` sets the
    current shape's radius; a tag picks a shape, with its defaults unless
    it is the current one).

    Raises:
        InputError: the layer gives both `cylinder:` and `object:`.
    """
    tree = layer.tree()
    if not isinstance(tree, dict) or not ({"cylinder", "object"} & set(tree)):
        return layer
    if "cylinder" in tree:
        if "object" in tree:
            raise InputError(layer.label, "cylinder", "give the object once, as `object:` "
                             "(`cylinder:` is its old name)")
        old = tree.pop("cylinder")
        tree["object"] = {**old, tagged_yaml.TAG_KEY: "!Cylinder"} if isinstance(
            old, dict) else old
    shape = tree["object"]
    if isinstance(shape, dict) and tagged_yaml.TAG_KEY not in shape:
        tree["object"] = {**shape, tagged_yaml.TAG_KEY: objects.shape_tag(scenario.object)}
    return dataclasses.replace(layer, text=tagged_yaml.dump(tree), filename=None)


def world_layer(layer: YamlLayer, scenario: Scenario) -> YamlLayer:
    """The layer with an untagged `world:` mapping given the tag of the world
    the layers before it chose (`world: {closing: together}` sets a field
    of the current world; `world: {}` keeps it)."""
    tree = layer.tree()
    if not isinstance(tree, dict) or not isinstance(tree.get("world"), dict) \
            or tagged_yaml.TAG_KEY in tree["world"]:
        return layer
    tree["world"] = {**tree["world"], tagged_yaml.TAG_KEY: world_tag(scenario.world)}
    return dataclasses.replace(layer, text=tagged_yaml.dump(tree), filename=None)


def _prepare_layer(layer: YamlLayer, scenario: Scenario) -> YamlLayer:
    return world_layer(object_layer(layer, scenario), scenario)


def scenario_from_layers(layers: Sequence[YamlLayer], *,
                         scenario: Scenario | None = None) -> Scenario:
    """Applies the layers, in order, over `scenario` (default: the defaults).

    Starting from the defaults, a switch probe that no layer gives is half
    the probes (20 of the default 40).

    Returns:
        The scenario, not yet checked (validate_scenario).

    Raises:
        InputError: a layer that does not load, naming it and the field.
    """
    result = load_layers(Scenario, scenario if scenario is not None else Scenario(), layers,
                         prepare=_prepare_layer)
    if scenario is None and not any(_sets_switch_probe(layer) for layer in layers):
        probes = result.experiment.probes
        if _is_whole(probes) and probes >= 1:
            result = dataclasses.replace(result, experiment=dataclasses.replace(
                result.experiment, switch_probe=max(1, probes // 2)))
    return result


def load_scenario(*, filename: str | None = None, text: str | None = None,
                  scenario: Scenario | None = None,
                  experiments: Sequence[str] = EXPERIMENTS) -> Scenario:
    """Loads a scenario: defaults (or `scenario`), then `filename`, then inline
    `text`, checked for `experiments` (see validate_scenario).

    Raises:
        InputError: one line naming what is wrong (unknown key, wrong type,
            bad value, YAML that does not parse, missing file).
    """
    layers = []
    if filename is not None:
        layers.append(YamlLayer(label=str(filename), option="--scenario",
                                filename=str(filename)))
    if text is not None:
        layers.append(YamlLayer(label="--scenario-text", option="--scenario-text", text=text))
    return validate_scenario(scenario_from_layers(layers, scenario=scenario),
                             experiments=experiments)


def scenario_to_yaml(scenario: Scenario) -> str:
    """The fully resolved scenario as YAML, loadable by load_scenario."""
    return yaml_dump_typed(scenario)
