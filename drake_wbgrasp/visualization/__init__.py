"""Meshcat visualization of a grasp trial, and the helpers the notebooks use.

`run_trial_with_meshcat` runs one trial with Drake's MeshcatVisualizer (the
arm-hand, its tactile regions and the object) and a `ContactVisualizer`
that draws, live, what the controller senses: a sphere at each tactile
region's contact position, an arrow along its sensed normal, and the net
force and net moment of the paper's "all contacts" as arrows. With
`record_html` the whole trial is recorded and written as Meshcat's static
HTML, a self-contained file that replays in a browser with no server.

The visualizer is kept out of the physics: `build_visualized_diagram` nests
the unchanged grasp diagram of `drake_wbgrasp.trial.diagram` in an outer diagram
and connects the `ContactVisualizer` to the grasp diagram's exported tactile
ports; it only reads them, in publish events, and has no state or outputs.

The rest is for the notebooks (`notebooks/`): reading the sensed contacts and
the controller's last probe from a context, comparing sensed contacts with the
true object's surface, taking one probe apart step by step
(`explain_probe`), and drawing a probe in Meshcat. The true object's geometry
is used only here, to judge the sensing; the controller never sees it.

The modules: drawing (the contact drawing in Meshcat), live (a trial drawn
and recorded), twoarm_replay (the same for two arms, and its camera),
inspection (reading and judging a grasp), probe_breakdown (one probe step by
step).
"""

from drake_wbgrasp.visualization.drawing import (
    CONTACTS_PREFIX,
    PROBE_PREFIX,
    ContactStyle,
    ContactVisualizer,
    draw_probe,
    net_wrench,
)
from drake_wbgrasp.visualization.inspection import (
    SurfaceError,
    fingers_across_axis_deg,
    last_probe,
    object_pose,
    opposition_angle_deg,
    palm_pads_angle_deg,
    plot_probe_curves,
    plot_sensed_vs_true,
    probe_contacts,
    sensed_contacts,
    show_start,
    surface_errors,
)
from drake_wbgrasp.visualization.live import (
    CONTACT_PUBLISH_PERIOD,
    RECORDING_FPS,
    VisualizedTrialRunner,
    add_contact_visualizer,
    build_visualized_diagram,
    grasp_camera,
    html_commands,
    html_scene_paths,
    look_at_grasp,
    object_visual_path,
    run_trial_with_meshcat,
    set_object_opacity,
    write_static_html,
)
from drake_wbgrasp.visualization.probe_breakdown import ProbeBreakdown, explain_probe
from drake_wbgrasp.visualization.twoarm_replay import VisualizedTwoArmTrialRunner, twoarm_camera

__all__ = [
    "CONTACTS_PREFIX", "CONTACT_PUBLISH_PERIOD", "PROBE_PREFIX",
    "RECORDING_FPS", "ContactStyle", "ContactVisualizer", "ProbeBreakdown", "SurfaceError",
    "VisualizedTrialRunner", "VisualizedTwoArmTrialRunner", "add_contact_visualizer",
    "build_visualized_diagram",
    "draw_probe", "explain_probe", "fingers_across_axis_deg", "grasp_camera",
    "html_commands", "html_scene_paths", "last_probe", "look_at_grasp", "net_wrench", "object_pose",
    "object_visual_path",
    "opposition_angle_deg", "palm_pads_angle_deg", "plot_probe_curves", "plot_sensed_vs_true",
    "probe_contacts", "run_trial_with_meshcat", "sensed_contacts",
    "set_object_opacity", "show_start", "surface_errors", "twoarm_camera", "write_static_html",
]
