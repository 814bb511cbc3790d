"""The grasp controller: the probe/regrasp state machine of paper section 3.

The LeafSystem (`grasp_controller`) with its phases (`phases`, `probe`),
sensing and the search's decisions (`sensing`), the hand's speed laws
(`speed_laws`), what the controller knows of the robot (`hand_model`) and
the opposition-space sequencer (`sequencer`). It knows the object only
through the station's tactile ports.
"""
