seed: 0
world: {}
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
robot: !UpperBody
  model_url: package://drake_wbgrasp/sdf/upper_body.sdf
  start_clearance: 0.015
  start_tilt_deg_max: 10.0
  object_offset_max: [0.0, 0.02, 0.02]
  object_yaw_deg_max: 0.0
  start_wrist_rear: false
model_url: package://drake_wbgrasp/sdf/hand_arm.sdf
object:
  radius: 0.135
  length: 0.3
  position: [0.264907469, 0.0, 0.24]
  rpy_deg: [0.0, 0.0, 0.0]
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
- name: palms
  virtual_fingers:
  - name: right_palm
    regions: [right_palm_thumb_base, right_palm_finger_base]
  - name: left_palm
    regions: [left_palm_thumb_base, left_palm_finger_base]
  move_arm: true
  move_hand: false
  regrasp_noise: 0.018
- name: thumb_fingers_right
  virtual_fingers:
  - name: right_thumb
    regions: [right_thumb_distal, right_palm_thumb_base]
  - name: right_fingers
    regions: [right_palm_finger_base, right_index_distal, right_middle_distal, right_ring_distal,
      right_little_distal]
  move_arm: false
  move_hand: true
  move_wrist: true
  regrasp_noise: 0.34
- name: thumb_fingers_left
  virtual_fingers:
  - name: left_thumb
    regions: [left_thumb_distal, left_palm_thumb_base]
  - name: left_fingers
    regions: [left_palm_finger_base, left_index_distal, left_middle_distal, left_ring_distal,
      left_little_distal]
  move_arm: false
  move_hand: true
  move_wrist: true
  regrasp_noise: 0.34
- name: fingers_right
  virtual_fingers:
  - name: right_thumb_tip
    regions: [right_thumb_distal]
  - name: right_dexterous_tips
    regions: [right_index_distal, right_middle_distal]
  - name: right_grasping_tips
    regions: [right_ring_distal, right_little_distal]
  move_arm: false
  move_hand: true
  move_wrist: false
  regrasp_noise: 0.34
- name: fingers_left
  virtual_fingers:
  - name: left_thumb_tip
    regions: [left_thumb_distal]
  - name: left_dexterous_tips
    regions: [left_index_distal, left_middle_distal]
  - name: left_grasping_tips
    regions: [left_ring_distal, left_little_distal]
  move_arm: false
  move_hand: true
  move_wrist: false
  regrasp_noise: 0.34
- name: arms_chest
  virtual_fingers:
  - name: chest
    regions: [chest]
  - name: right_forearm
    regions: [right_forearm_sleeve]
  - name: left_forearm
    regions: [left_forearm_sleeve]
  move_arm: true
  move_hand: false
  regrasp_noise: 0.018
experiment:
  trials: 5
  probes: 40
  switch_probe: 20
max_penetration: 0.003
metric_regions: [chest, right_forearm_sleeve, left_forearm_sleeve, right_palm_thumb_base,
  right_palm_finger_base, right_thumb_distal, right_index_distal, right_middle_distal,
  right_ring_distal, right_little_distal, left_palm_thumb_base, left_palm_finger_base,
  left_thumb_distal, left_index_distal, left_middle_distal, left_ring_distal, left_little_distal]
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
schedules:
- name: drum-sequence
  spaces: [arms_chest, palms, thumb_fingers_right, thumb_fingers_left]
  stage_ends: []
- name: drum-no-proximal
  spaces: [palms, thumb_fingers_right, thumb_fingers_left]
  stage_ends: []
