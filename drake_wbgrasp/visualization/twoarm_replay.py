"""A two-armed trial drawn in Meshcat and recorded as an HTML replay.

`VisualizedTwoArmTrialRunner` is `live.VisualizedTrialRunner` for a robot
with two hands (`trial.twoarm_runner.TwoArmTrialRunner`: the object at a new
random pose each trial, a diagram a trial): the same drawing, recording and
file names, with the camera of `twoarm_camera` pointed at each trial's
object and the object drawn see-through at the end of the trial (so in the
whole replay, whose objects are those of the trial's end).
"""

from __future__ import annotations

import math

import numpy as np

from drake_wbgrasp.scenario.schema import Scenario
from drake_wbgrasp.station.object_geometry import object_geometry, object_pose
from drake_wbgrasp.trial.twoarm_runner import TwoArmTrialRunner
from drake_wbgrasp.visualization.live import VisualizedTrialRunner, set_object_opacity

#: Meshcat's path of the viewer's camera (a three.js PerspectiveCamera).
CAMERA_PATH = "/Cameras/default/rotated/<object>"
#: [ours] The two-armed replay's vertical field of view, degrees, set on
#: the viewer (Meshcat's own is 75): a longer lens from farther off, so that
#: the nearer hand is not drawn much larger than the other and the hands
#: beside the object are not hidden behind its edges.
FOV_DEG = 35.0
#: [ours] How far beyond the object's side each hand reaches, m: the
#: start's clearance (1.5 cm), the palm and the closed fingers (about 4 cm),
#: and as much again so that the hands stay clear of the edge of the view.
HAND_REACH = 0.10
#: [ours] The camera's height above the horizontal, degrees: the object's
#: top, both thumbs and both forearms in view.
ELEVATION_DEG = 35.0
#: [ours] How far the camera is turned about the vertical from straight in
#: front of the object toward the right hand, degrees: from straight in
#: front each hand is seen edge on (fingertips toward the camera); turned,
#: the right hand shows its back and fingers, the left its palm through the
#: see-through object.
YAW_DEG = 30.0
#: [ours] The part of the view's height the framed width fills.
FILL = 0.9
#: [ours] The object's opacity in a two-armed replay: it stands between the
#: two hands, so no camera sees both palms through an opaque object.
OBJECT_ALPHA = 0.4


def twoarm_camera(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The two-armed replay's camera (position, target), world, m.

    [ours] The rule: the target is the object's centre, which a two-armed
    start puts midway between the palms (each palm on one side of the
    object along its frame's y, `trial.twoarm_starts.side_palm_pose`). The
    camera stands in front of the object (its +x, away from the chest,
    where the fingers point), turned YAW_DEG about the vertical toward the
    right hand (the object's -y) and ELEVATION_DEG above the horizontal,
    looking back at the centre. Its distance: the object's reach to the
    front plus the one at which the framed width (the object's reach across
    plus HAND_REACH on each side) fills FILL of the height of a view of
    FOV_DEG. Both hands, the object and the forearms are in view, the chest
    behind them.
    """
    X_WO = object_pose(scenario.object)
    geometry = object_geometry(scenario.object)
    target = X_WO.translation()
    up = np.array([0.0, 0.0, 1.0])
    front = np.array(X_WO.rotation().col(0))
    front = front - (front @ up) * up
    front /= np.linalg.norm(front)  # the object's x, level (it turns about the vertical)
    left = np.cross(up, front)  # the object's +y, the left hand's side
    yaw, elevation = math.radians(YAW_DEG), math.radians(ELEVATION_DEG)
    direction = (math.cos(elevation) * (math.cos(yaw) * front - math.sin(yaw) * left)
                 + math.sin(elevation) * up)
    half_width = geometry.top_height(np.array([0.0, 1.0, 0.0])) + HAND_REACH
    reach = geometry.top_height(np.array([1.0, 0.0, 0.0]))
    distance = reach + half_width / (FILL * math.tan(math.radians(FOV_DEG) / 2))
    return target + distance * direction, target


def point_twoarm_camera(meshcat, scenario: Scenario) -> None:
    """Sets Meshcat's camera to `twoarm_camera` and FOV_DEG."""
    meshcat.SetProperty(CAMERA_PATH, "fov", FOV_DEG)
    meshcat.SetCameraPose(*twoarm_camera(scenario))


class VisualizedTwoArmTrialRunner(VisualizedTrialRunner, TwoArmTrialRunner):
    """A TwoArmTrialRunner whose diagrams draw in Meshcat (see the module).

    Takes VisualizedTrialRunner's arguments. Each trial's start moves the
    object, so builds new diagrams, and points the camera at the trial's
    object (`twoarm_camera`); the trials are TwoArmTrialRunner's.
    """

    def __init__(self, scenario: Scenario, meshcat=None, **options):
        super().__init__(scenario, meshcat, **options)
        point_twoarm_camera(self.meshcat, scenario)

    def initial_condition(self, trial: int) -> dict:
        """The trial's start (TwoArmTrialRunner's, which forgets the
        diagrams: the visualized ones too), the camera pointed at its object."""
        initial = super().initial_condition(trial)
        point_twoarm_camera(self.meshcat, self.scenario)
        return initial

    def _publish_final(self, experiment: str) -> None:
        super()._publish_final(experiment)
        # The diagram's initialization drew the object opaque; the shape is
        # the trial's (only its pose moves, and the visualizer poses it).
        set_object_opacity(self.meshcat, self.scenario, OBJECT_ALPHA)
