seed: 0
world: !Kinematic
  contact_distance: 0.0002
  contact_tolerance: 0.0001
  max_corner_travel: 0.004
  min_corner_travel: 0.001
  closing: base_outward
  motion_tolerance: 1.0e-06
  max_iterations: 100
plant_config:
  time_step: 0.01
  use_sampled_output_ports: true
  penetration_allowance: 0.001
  stiction_tolerance: 0.0001
  contact_model: hydroelastic_with_fallback
  discrete_contact_approximation: sap
  sap_near_rigid_threshold: 0.0
  contact_surface_representation: polygon
  adjacent_bodies_collision_filters: true
robot: {}
model_url: package://drake_wbgrasp/sdf/variants/pads_graspit.sdf
object:
  radius: 0.04
  length: 0.3
  position: [0.0, 0.0, 0.0]
  rpy_deg: [0.0, 90.0, 0.0]
  mesh_resolution_hint: 0.01
  mu: 1.0
robot_start:
  yaw_deg_range: [-90.0, 90.0]
  tilt_deg_max: 10.0
  offset_along_axis_max: 0.02
  offset_across_axis_max: 0.01
  clearance: 0.015
controller:
  period: 0.01
  contact_force_threshold: 0.05
  step_size: 0.01
  assumed_radius: 0.05
  backtrack_shrink: 0.5
  min_step_scale: 0.125
  max_reacquire: 2
  lift_distance: 0.006
  finger_lift: 1.5
  palm_speed: 0.04
  finger_speed: 4.0
  finger_tip_speed: 0.15
  joint_limit_margin: 0.01
  damping: 0.01
  rate_gain: 10.0
  lift_rate_gain: 25.0
  motion_tolerance: 0.001
  stall_share: 0.1
  max_phase_time: 1.5
  palm_close_time: 0.6
  palm_return_speed: 0.06
  palm_slow_zone: 0.003
  finger_return_speed: 12.0
  finger_return_tip_speed: 0.3
  finger_slow_zone: 0.006
  finger_return_ramp_time: 0.03
  finger_return_clearance: 0.004
  lift_tolerance: 0.002
  finger_open_speed: 12.0
  finger_open_margin: 0.05
  finger_open_ramp_time: 0.015
  assume_convex: true
opposition_spaces:
- name: palmar
  virtual_fingers:
  - name: thumb_base
    regions: [palm_thumb_base]
  - name: finger_base
    regions: [palm_finger_base]
  move_arm: true
  move_hand: false
  regrasp_noise: 0.018
- name: thumb_fingers
  virtual_fingers:
  - name: thumb
    regions: [thumb_distal, palm_thumb_base]
  - name: fingers
    regions: [palm_finger_base, index_distal, middle_distal, ring_distal, little_distal]
  move_arm: true
  move_hand: true
  regrasp_noise: 0.34
experiment:
  trials: 40
  probes: 40
  switch_probe: 20
max_penetration: 0.003
metric_regions: [palm_thumb_base, palm_finger_base, thumb_distal, index_distal, middle_distal,
  ring_distal, little_distal]
hold_test:
  enabled: false
  mass_kg: 0.5
  squeeze_rad: 0.1
  settle_s: 0.2
  duration_s: 1.0
  max_translation_m: 0.005
  max_rotation_deg: 5.0
  ramp_rate_n_per_s: 20.0
  max_force_n: 40.0
  max_penetration_m: 0.005
schedules: []
