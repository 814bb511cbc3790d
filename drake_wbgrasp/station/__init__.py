"""The world the controller acts in: the robot, the object, contact and touch.

A station is built by a factory chosen by the scenario's `world:` field
(`worlds`) and exports its ports by name, as Drake's hardware_sim and the
manipulation course's MakeHardwareStation do; the grasp diagram
(`trial.diagram`) connects the controller, the sequencer and the logger to
whatever station it is given. Here too: the scene (`scene`), the object's
true geometry (`object_geometry`, `triangle_mesh`, `object_files`), the
penetration watch (`penetration`), the hydroelastic tactile sensor
(`tactile`) and the robot's actuated kinematics (`kinematics`).
"""
