"""Virtual fingers and opposition spaces, and their proximal-to-distal order.

[paper §4.1-4.3] A virtual finger (VF) is a group of contacts that acts as a
single contact; an opposition space is two or more VFs that oppose each other;
opposition spaces are run from the most proximal (closest to the kinematic
root) to the most distal.

Opposition spaces are plain keyword-only dataclasses so that scenarios can
load them with ``pydrake.common.yaml.yaml_load_typed``. Contacts are named by
tactile region (e.g. ``"palm_thumb_base"``); which body carries each region is
the scene's business, not this module's.
"""

import copy
import dataclasses

import numpy as np

from drake_wbgrasp.grasp import grasp_math


@dataclasses.dataclass(kw_only=True)
class VirtualFinger:
    """A group of tactile regions that acts as one contact [paper §4.1].

    Attributes:
        name: Name of the virtual finger, for logs and messages.
        regions: Names of the tactile regions that make up the VF. Their sensed
            positions and normals are averaged into one contact (eqs. 5-6), and
            each member in contact executes the VF's displacement.
    """

    name: str = ""
    regions: list[str] = dataclasses.field(default_factory=list)


@dataclasses.dataclass(kw_only=True)
class OppositionSpace:
    """Two or more virtual fingers that oppose each other [paper §4.2].

    Attributes:
        name: Name of the opposition space, for logs and messages.
        virtual_fingers: The VFs whose net wrench the controller minimises; at
            least two, with no region in two of them.
        move_arm: Whether the controller may move the arm's joints to displace
            this space's contacts.
        move_hand: Whether the controller may move the hand's joints (fingers,
            thumb, palm cup) to displace this space's contacts.
        move_wrist: Whether it may move the wrists' joints (on a robot
            that names them: `station.robots`); None (the default): as
            move_arm, the wrist being part of the arm.
        regrasp_noise: the re-grasp noise of this space's error, N^2: a
            probe whose error exceeds the best grasp's by more than this is
            a rise (the search goes back to the best grasp with a smaller
            step): the 90th percentile of the change of the error between
            successive probes when the grasp is probed again without moving
            (docs/method.md, "Steps that converge"; docs/tuning.md tells on
            which runs the defaults were taken).
    """

    name: str = ""
    virtual_fingers: list[VirtualFinger] = dataclasses.field(default_factory=list)
    move_arm: bool = True
    move_hand: bool = True
    move_wrist: bool | None = None
    regrasp_noise: float = 0.0

    def regions(self) -> list[str]:
        """Returns every member region of the space, VF by VF, in order."""
        return [region for finger in self.virtual_fingers for region in finger.regions]


# [paper §4.2, Fig. 2b, §5.1] Palmar opposition: the palm contact at the base
# of the thumb against the one at the base of the fingers. Both are on the
# rigid palm, so "the controller can move the contacts only by reorienting the
# entire hand": the arm alone moves them.
PALMAR = OppositionSpace(
    name="palmar",
    virtual_fingers=[
        VirtualFinger(name="thumb_base", regions=["palm_thumb_base"]),
        VirtualFinger(name="finger_base", regions=["palm_finger_base"]),
    ],
    move_arm=True,
    move_hand=False,
    regrasp_noise=0.018,  # N^2, docs/tuning.md "Re-grasp noise"
)

# [paper §5.2, Fig. 2a] Thumb-fingers opposition: VF1 is the thumb tip with the
# palm contact at the thumb's base; VF2 is the palm contact at the fingers'
# base with the fingertips. [ours] Arm and hand may both move these contacts.
THUMB_FINGERS = OppositionSpace(
    name="thumb_fingers",
    virtual_fingers=[
        VirtualFinger(name="thumb", regions=["thumb_distal", "palm_thumb_base"]),
        VirtualFinger(
            name="fingers",
            regions=[
                "palm_finger_base",
                "index_distal",
                "middle_distal",
                "ring_distal",
                "little_distal",
            ],
        ),
    ],
    move_arm=True,
    move_hand=True,
    # The fingertips' contacts vary from probe to probe more than the rigid
    # palm's.
    regrasp_noise=0.34,  # N^2, docs/tuning.md "Re-grasp noise"
)


def default_opposition_spaces() -> list[OppositionSpace]:
    """Returns fresh copies of the paper's two opposition spaces.

    Returns:
        ``[PALMAR, THUMB_FINGERS]`` as deep copies, so callers may edit them
        without changing the module's defaults.
    """
    return [copy.deepcopy(PALMAR), copy.deepcopy(THUMB_FINGERS)]


def validate_opposition_space(space: OppositionSpace, known_regions: set[str]) -> None:
    """Checks that an opposition space is well formed.

    Args:
        space: The opposition space to check.
        known_regions: Names of the tactile regions the robot has.

    Raises:
        ValueError: With a one-line message naming the field, the offending
            value and what is allowed, if the space has fewer than two VFs, a
            VF has no region, a region is unknown, or a region is in two VFs.
    """
    if not space.regrasp_noise >= 0.0:
        raise ValueError(f"OppositionSpace {space.name!r}: regrasp_noise "
                         f"{space.regrasp_noise!r} is not allowed; expected >= 0 N^2")
    count = len(space.virtual_fingers)
    if count < 2:
        raise ValueError(
            f"OppositionSpace {space.name!r}: virtual_fingers has {count} "
            "entries; at least 2 are required (an opposition needs two sides)"
        )
    owner: dict[str, str] = {}
    for finger in space.virtual_fingers:
        if not finger.regions:
            raise ValueError(
                f"OppositionSpace {space.name!r}: virtual_fingers[{finger.name!r}]"
                ".regions is empty; at least 1 region is required"
            )
        for region in finger.regions:
            if region not in known_regions:
                raise ValueError(
                    f"OppositionSpace {space.name!r}: virtual_fingers"
                    f"[{finger.name!r}].regions has {region!r}, which is not a "
                    f"known region; allowed: {sorted(known_regions)}"
                )
            if region in owner:
                raise ValueError(
                    f"OppositionSpace {space.name!r}: virtual_fingers"
                    f"[{finger.name!r}].regions has {region!r}, already in "
                    f"virtual finger {owner[region]!r}; a region may belong to "
                    "only one virtual finger"
                )
            owner[region] = finger.name


def _fingers_in_contact(
    space: OppositionSpace, sensed: dict[str, tuple[np.ndarray, np.ndarray]]
) -> list[tuple[list[str], np.ndarray, np.ndarray]]:
    """Builds each VF of the space from its members in contact (eqs. 5-6).

    Args:
        space: The opposition space.
        sensed: Maps each region in contact to (position (3,), unit normal (3,))
            in the world frame.

    Returns:
        One ``(members_in_contact, x_vf, n_vf)`` per VF with at least one
        member in contact, in the space's VF order; VFs with none are left
        out (callers that score a grasp check `SpaceProbe.complete`).
    """
    fingers = []
    for finger in space.virtual_fingers:
        members = [region for region in finger.regions if region in sensed]
        if not members:
            continue
        positions = np.array([sensed[region][0] for region in members], dtype=float)
        normals = np.array([sensed[region][1] for region in members], dtype=float)
        position, normal = grasp_math.virtual_finger(positions, normals)
        fingers.append((members, position, normal))
    return fingers


@dataclasses.dataclass(frozen=True)
class SpaceProbe:
    """What one probe senses of an opposition space, and the step it asks.

    Attributes:
        complete: every virtual finger has at least one member in touch. An
            incomplete probe is not a grasp of the space: dropping the
            missing VF would make a lost contact look like a smaller error
            (docs/method.md, "Complete probes").
        missing_fingers: names of the VFs with no member in touch.
        missing_regions: the space's member regions not in touch.
        force: net force (3,) over the VFs in touch.
        moment: net moment (3,) about the VFs' centroid.
        error: ε = fᵀf + mᵀm / L² over the VFs in touch.
        step: the regrasp step on the VFs (None when incomplete or fewer
            than two VFs are in touch).
        displacements: every member region in touch -> its VF's
            displacement (3,), m (zeros when there is no step).
    """

    complete: bool
    missing_fingers: tuple[str, ...]
    missing_regions: tuple[str, ...]
    force: np.ndarray
    moment: np.ndarray
    error: float
    step: grasp_math.RegraspStep | None
    displacements: dict[str, np.ndarray]


def evaluate_space(
    space: OppositionSpace,
    sensed: dict[str, tuple[np.ndarray, np.ndarray]],
    *,
    step_size: float,
    assumed_radius: float,
    moment_length: float,
) -> SpaceProbe:
    """Wrench, error, completeness and regrasp step of a space at one probe.

    [paper §4.1] The controller computes force, moment and displacements on
    the virtual fingers, and "each of the member contacts executes the same
    displacement" as its VF.

    Args:
        space: The active opposition space.
        sensed: Maps each tactile region in contact to (position (3,) in m,
            unit normal (3,) into the object), world frame. Regions that are
            not in the space are ignored.
        step_size, assumed_radius, moment_length: as in
            `grasp_math.regrasp_step`.

    Returns:
        The space's `SpaceProbe`.
    """
    fingers = _fingers_in_contact(space, sensed)
    missing_fingers = tuple(finger.name for finger in space.virtual_fingers
                            if not any(region in sensed for region in finger.regions))
    missing_regions = tuple(region for region in space.regions() if region not in sensed)
    if fingers:
        positions = np.array([position for _, position, _ in fingers])
        normals = np.array([normal for _, _, normal in fingers])
        force = grasp_math.net_force(normals)
        moment = grasp_math.net_moment(positions, normals)
    else:
        force, moment = np.zeros(3), np.zeros(3)
    error = float(force @ force + moment @ moment / moment_length**2)
    complete = not missing_fingers
    step = None
    displacements = {region: np.zeros(3) for members, _, _ in fingers for region in members}
    if complete and len(fingers) >= 2:
        step = grasp_math.regrasp_step(
            positions, normals, step_size=step_size,
            assumed_radius=assumed_radius, moment_length=moment_length)
        for (members, _, _), displacement in zip(fingers, step.displacements, strict=True):
            for region in members:
                displacements[region] = displacement.copy()
    return SpaceProbe(complete=complete, missing_fingers=missing_fingers,
                      missing_regions=missing_regions, force=force, moment=moment,
                      error=error, step=step, displacements=displacements)


def space_displacements(
    space: OppositionSpace,
    sensed: dict[str, tuple[np.ndarray, np.ndarray]],
    **step_options,
) -> dict[str, np.ndarray]:
    """The displacements of `evaluate_space` alone: every member region of
    the space in contact -> its displacement (3,), m; all zeros when the
    probe is incomplete."""
    return evaluate_space(space, sensed, **step_options).displacements


def space_wrench(
    space: OppositionSpace, sensed: dict[str, tuple[np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray]:
    """Net force and moment over the space's virtual fingers in contact.

    Args:
        space: The opposition space.
        sensed: Maps each tactile region in contact to (position, normal).

    Returns:
        ``(f, m)``: net force (3,) and net moment about the VFs' centroid (3,)
        of the VFs with a member in contact; zeros if there are none (a
        stage of several spaces, `stages.SpaceStage`: its own `wrench`).
    """
    if hasattr(space, "wrench"):
        return space.wrench(sensed)
    fingers = _fingers_in_contact(space, sensed)
    if not fingers:
        return np.zeros(3), np.zeros(3)
    positions = np.array([position for _, position, _ in fingers])
    normals = np.array([normal for _, _, normal in fingers])
    return grasp_math.net_force(normals), grasp_math.net_moment(positions, normals)


def space_depth(space: OppositionSpace, region_depth: dict[str, float]) -> float:
    """Distance of an opposition space from the kinematic root [paper §4.3].

    [ours] A VF's depth is the mean depth of its regions; a space's depth is
    the mean over its VFs.

    Args:
        space: The opposition space.
        region_depth: Maps each region to its depth (e.g. joints to the root).

    Returns:
        The space's depth, in the units of ``region_depth``.

    Raises:
        ValueError: If a region has no depth or the space has no VF.
    """
    if not space.virtual_fingers:
        raise ValueError(
            f"OppositionSpace {space.name!r}: virtual_fingers is empty; at "
            "least 1 is required to compute a depth"
        )
    finger_depths = []
    for finger in space.virtual_fingers:
        for region in finger.regions:
            if region not in region_depth:
                raise ValueError(
                    f"region_depth: has no entry for {region!r} of virtual "
                    f"finger {finger.name!r}; known: {sorted(region_depth)}"
                )
        if not finger.regions:
            raise ValueError(
                f"OppositionSpace {space.name!r}: virtual_fingers"
                f"[{finger.name!r}].regions is empty; at least 1 is required"
            )
        finger_depths.append(
            float(np.mean([region_depth[region] for region in finger.regions]))
        )
    return float(np.mean(finger_depths))


def order_proximal_to_distal(
    spaces: list[OppositionSpace],
    region_depth: dict[str, float],
    tolerance: float = 0.5,
) -> list[list[OppositionSpace]]:
    """Groups opposition spaces into stages, most proximal first [paper §4.3].

    [paper §4.3] Contacts/VFs are sorted from proximal to distal and those "at
    approximately the same distance from the kinematic root" are organised
    together; the most proximal is run first. [ours] Spaces are sorted by
    ``space_depth`` (stable, so ties keep their input order); a space joins the
    current stage if its depth is within ``tolerance`` of the stage's first
    space, otherwise it starts a new stage.

    Args:
        spaces: The opposition spaces to order.
        region_depth: Maps each region to its depth.
        tolerance: Largest depth difference within one stage, ≥ 0.

    Returns:
        The stages, proximal first; each stage is a list of spaces.
    """
    depths = [space_depth(space, region_depth) for space in spaces]
    order = sorted(range(len(spaces)), key=lambda index: depths[index])
    stages: list[list[OppositionSpace]] = []
    stage_depth = 0.0
    for index in order:
        if stages and depths[index] - stage_depth <= tolerance:
            stages[-1].append(spaces[index])
        else:
            stages.append([spaces[index]])
            stage_depth = depths[index]
    return stages


def region_depths_from_plant(
    plant, region_bodies: dict[str, str], model_instance
) -> dict[str, float]:
    """Depth of each tactile region: movable joints between its body and world.

    Walks the plant's joints from each region's body (as a joint's child) to
    its parent, up to the world body, counting every joint that has at least
    one degree of freedom (welds and other zero-DOF joints are not counted).

    Args:
        plant: A ``pydrake.multibody.plant.MultibodyPlant`` (float), finalized
            or not.
        region_bodies: Maps each region name to the name of the body that
            carries it.
        model_instance: The ``ModelInstanceIndex`` in which the bodies are
            looked up by name.

    Returns:
        Maps each region name to its depth (a count of joints, as float).

    Raises:
        ValueError: If the walk from a body does not reach the world.
    """
    parent_joint = {}
    for joint_index in plant.GetJointIndices():
        joint = plant.get_joint(joint_index)
        parent_joint[joint.child_body().index()] = joint
    world_index = plant.world_body().index()

    depths = {}
    for region, body_name in region_bodies.items():
        body = plant.GetBodyByName(body_name, model_instance)
        body_index = body.index()
        depth = 0
        visited = set()
        while body_index != world_index:
            joint = parent_joint.get(body_index)
            if joint is None or body_index in visited:
                raise ValueError(
                    f"region_bodies: body {body_name!r} of region {region!r} "
                    "is not connected to the world by joints; a jointed tree "
                    "is required"
                )
            visited.add(body_index)
            if joint.num_velocities() > 0:
                depth += 1
            body_index = joint.parent_body().index()
        depths[region] = float(depth)
    return depths

