# The named scenarios of `python -m drake_wbgrasp.experiments --scenario-name NAME`.
# Each entry is applied over the defaults (drake_wbgrasp/scenario.py), then
# --scenario FILE, --scenario-text and the other options over it. A switch
# probe that no layer gives is half the probes.

# The paper's experiments as published: 40 trials x 40 probes each, the
# proximal-distal switch after probe 20 (the defaults).
paper: {}

# A first run: every experiment, 2 trials x 4 probes each (switch after
# probe 2); well under a minute on 2 cores.
smoke:
  experiment:
    trials: 2
    probes: 4

# Two arms and a chest (issue 26; the paper's section 4.3 box and its
# section 6 next step): the upper body in the kinematic world, a 30 x 20 x
# 20 cm box in front of the chest at a random pose (robot.object_offset_max,
# robot.object_yaw_deg_max). docs/twoarm.md tells where each number comes
# from. The experiments are the scenario's schedules:
#   python -m drake_wbgrasp.twoarm --scenario-name twoarm_box
twoarm_box:
  world: !Kinematic {}
  robot: !UpperBody {}
  object: !Box {size: [0.20, 0.30, 0.20], position: [0.28, 0.0, 0.25], rpy_deg: [0.0, 0.0, 0.0]}
  opposition_spaces: &twoarm_spaces
    - name: palms
      virtual_fingers:
        - {name: right_palm, regions: [right_palm_thumb_base, right_palm_finger_base]}
        - {name: left_palm, regions: [left_palm_thumb_base, left_palm_finger_base]}
      move_arm: true
      move_hand: false
      regrasp_noise: 0.018
    - name: thumb_fingers_right
      virtual_fingers:
        - {name: right_thumb, regions: [right_thumb_distal, right_palm_thumb_base]}
        - name: right_fingers
          regions: [right_palm_finger_base, right_index_distal, right_middle_distal,
                    right_ring_distal, right_little_distal]
      move_arm: false
      move_wrist: true
      move_hand: true
      regrasp_noise: 0.34
    - name: thumb_fingers_left
      virtual_fingers:
        - {name: left_thumb, regions: [left_thumb_distal, left_palm_thumb_base]}
        - name: left_fingers
          regions: [left_palm_finger_base, left_index_distal, left_middle_distal,
                    left_ring_distal, left_little_distal]
      move_arm: false
      move_wrist: true
      move_hand: true
      regrasp_noise: 0.34
    - name: fingers_right
      virtual_fingers:
        - {name: right_thumb_tip, regions: [right_thumb_distal]}
        - {name: right_dexterous_tips, regions: [right_index_distal, right_middle_distal]}
        - {name: right_grasping_tips, regions: [right_ring_distal, right_little_distal]}
      move_arm: false
      move_wrist: false
      move_hand: true
      regrasp_noise: 0.34
    - name: fingers_left
      virtual_fingers:
        - {name: left_thumb_tip, regions: [left_thumb_distal]}
        - {name: left_dexterous_tips, regions: [left_index_distal, left_middle_distal]}
        - {name: left_grasping_tips, regions: [left_ring_distal, left_little_distal]}
      move_arm: false
      move_wrist: false
      move_hand: true
      regrasp_noise: 0.34
    - name: arms_chest
      virtual_fingers:
        - {name: chest, regions: [chest]}
        - {name: right_forearm, regions: [right_forearm_sleeve]}
        - {name: left_forearm, regions: [left_forearm_sleeve]}
      move_arm: true
      move_hand: false
      regrasp_noise: 0.018
  metric_regions: &twoarm_hands
    [right_palm_thumb_base, right_palm_finger_base, right_thumb_distal, right_index_distal,
     right_middle_distal, right_ring_distal, right_little_distal,
     left_palm_thumb_base, left_palm_finger_base, left_thumb_distal, left_index_distal,
     left_middle_distal, left_ring_distal, left_little_distal]
  schedules: &box_schedules
    - {name: box-sequence, spaces: [palms, thumb_fingers_right, thumb_fingers_left,
                                    fingers_right, fingers_left]}
    - {name: box-palms, spaces: [palms]}
    - {name: box-thumb-fingers, spaces: [thumb_fingers_right, thumb_fingers_left]}
    - {name: box-fingers, spaces: [fingers_right, fingers_left]}
    - {name: box-no-proximal, spaces: [thumb_fingers_right, thumb_fingers_left,
                                       fingers_right, fingers_left]}
  experiment: {trials: 20, probes: 40}

# The drum: a cylinder of radius 13.5 cm (the middle of issue 26's 12-15 cm),
# its axis vertical, held against the chest (its side 0.1 mm from the chest
# pad, inside the touch band; no random offset toward the chest); arms and
# chest, then palms, then thumb-fingers.
twoarm_drum:
  world: !Kinematic {}
  robot: !UpperBody {object_offset_max: [0.0, 0.02, 0.02], object_yaw_deg_max: 0.0,
                     start_wrist_rear: false}
  object: !Cylinder {radius: 0.135, length: 0.30, position: [0.2651, 0.0, 0.24],
                     rpy_deg: [0.0, 0.0, 0.0]}
  opposition_spaces: *twoarm_spaces
  metric_regions: &drum_regions
    [chest, right_forearm_sleeve, left_forearm_sleeve,
     right_palm_thumb_base, right_palm_finger_base, right_thumb_distal, right_index_distal,
     right_middle_distal, right_ring_distal, right_little_distal,
     left_palm_thumb_base, left_palm_finger_base, left_thumb_distal, left_index_distal,
     left_middle_distal, left_ring_distal, left_little_distal]
  schedules: &drum_schedules
    - {name: drum-sequence, spaces: [arms_chest, palms, thumb_fingers_right,
                                     thumb_fingers_left]}
    - {name: drum-no-proximal, spaces: [palms, thumb_fingers_right, thumb_fingers_left]}
  experiment: {trials: 20, probes: 40}

# The same two experiments on physics (issue 26): the two-armed controller
# through the hydroelastic plant (`controller.twoarm_phases`).
#   python -m drake_wbgrasp.twoarm --scenario-name twoarm_box_hydroelastic --workers 2
twoarm_box_hydroelastic:
  world: !Hydroelastic {}
  robot: !UpperBody {}
  object: !Box {size: [0.20, 0.30, 0.20], position: [0.28, 0.0, 0.25], rpy_deg: [0.0, 0.0, 0.0]}
  opposition_spaces: *twoarm_spaces
  metric_regions: *twoarm_hands
  schedules: *box_schedules
  experiment: {trials: 20, probes: 40}

# On physics "held against the chest" is a contact: the drum's side 92.5 um
# inside the chest pad's surface (x 0.264907469 where the kinematic world's
# 0.1 mm gap is 0.2651), where the chest's contact force, read at rest from
# the contact surface (`tactile.static_contact_readings`), is 1.0 N: the
# force the kinematic world gives every touching region. The cylinder's
# rigid mesh is a prism inscribed in the circle: the chest first touches at
# 92.2 um, and the force then rises about 3 N per um (docs/twoarm.md).
twoarm_drum_hydroelastic:
  world: !Hydroelastic {}
  robot: !UpperBody {object_offset_max: [0.0, 0.02, 0.02], object_yaw_deg_max: 0.0,
                     start_wrist_rear: false}
  object: !Cylinder {radius: 0.135, length: 0.30, position: [0.264907469, 0.0, 0.24],
                     rpy_deg: [0.0, 0.0, 0.0]}
  opposition_spaces: *twoarm_spaces
  metric_regions: *drum_regions
  schedules: *drum_schedules
  experiment: {trials: 20, probes: 40}
