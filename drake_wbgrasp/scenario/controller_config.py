"""The grasp controller's parameters, a part of the scenario (`scenario.py`)."""

from dataclasses import dataclass


@dataclass(kw_only=True)
class ControllerConfig:
    """The grasp controller's parameters; the paper gives none of them.

    Attributes:
        period: controller update period, s (100 Hz: at finger_tip_speed a
            tactile corner moves at most 1.5 mm between two guard checks;
            docs/performance.md says what the Python systems cost).
        contact_force_threshold: contact force above which a tactile region
            counts as touching ("light contact"), N.
        step_size: the step's length along the negative gradient: the
            longest displacement of a virtual finger per probe at the full
            step, m (the step is normalised on purpose: docs/method.md,
            "Step"); the line search halves it on a rise.
        assumed_radius: radius R of the local-sphere model of the unknown
            surface used by the force gradient, m.
        moment_length: the length L that makes the moment error commensurate
            with the force error (eps = f'f + m'm / L^2), m; null: the
            assumed radius R (docs/method.md, "Units").
        backtrack_shrink: the step's factor at each backtrack, in (0, 1).
        min_step_scale: the smallest fraction of the full step the search
            shrinks to, in (0, 1].
        max_reacquire: how many times a probe lets go and closes again when
            a virtual finger of the active space has no member in touch,
            before it is logged incomplete (0: never).
        lift_distance: how far the palm backs off along its normal before a
            displacement, m.
        finger_lift: how far each hand joint opens before a displacement,
            rad.
        palm_speed: speed of the palm's guarded approach, m/s.
        finger_speed: closing rate of each hand joint, rad/s.
        finger_tip_speed: the closing rate of a hand joint is lowered so
            that no corner of a tactile region it moves goes faster than
            this, m/s (at 100 Hz: a tick's travel before the guard sees a
            touch).
        joint_limit_margin: commands stay this far inside each joint limit,
            rad.
        damping: damping of the damped least-squares resolved-rate solve,
            m (units of the task error).
        rate_gain: proportional gain of the displacement's resolved-rate
            loop, 1/s.
        lift_rate_gain: the same for the lift, which moves away from the
            object and need not be gentle, 1/s.
        motion_tolerance: a resolved-rate motion ends when every contact is
            within this distance of its target, m.
        stall_share: a resolved-rate motion (a displacement, a return to
            the best grasp) also ends when its largest point error has
            shrunk, over `phases.STALL_TIME` (0.05 s), by less than this
            share of what the speed bounds let that point move in those
            ticks: it has stopped progressing (blocked, or creeping toward
            a compromise); in [0, 1]; 0: never on progress, only on joint
            speed, tolerance, a collision or max_phase_time (docs/method.md,
            "Step").
        max_phase_time: longest time any phase may take before it ends
            anyway, s.
        palm_close_time: longest time the palm approaches before the fingers
            close anyway, s.
        palm_return_speed: re-acquisition: the palm's approach speed over
            the part of its lift it knows is clear (lift_distance less
            palm_slow_zone; not at the first probe), m/s.
        palm_slow_zone: the last part of the palm's return taken at
            palm_speed, m.
        finger_return_speed: re-acquisition: the hand joints' rate back
            through their lift's opening, less finger_slow_zone, all
            together while the palm approaches (not at the first probe),
            rad/s.
        finger_open_speed: the hand joints' opening rate during the lift,
            rad/s.
        finger_open_margin: the lift's opening stops this far inside each
            hand joint's open limit (and at least joint_limit_margin), rad.
        finger_open_ramp_time: the opening starts at the closing rate and
            rises by the angle opened so far over this time, up to
            finger_open_speed, and tapers back to the closing rate by the
            angle still to open over the same time, s (0: no ramp; the
            joints open at finger_open_speed throughout).
        lift_tolerance: the lift ends when the palm is within this distance
            of its lifted pose and the hand is open (or, before a
            displacement that moves only the arm, nothing touches: the hand
            opens on during it), m.
        finger_return_tip_speed: the fast return's rate of a joint is
            lowered so that no tactile corner it moves goes faster than
            this, m/s.
        finger_slow_zone: the last part of each joint's return, taken at
            the closing rate in the proximal-to-distal order, as travel of
            the fastest tactile corner the joint moves, m; the controller
            adds how far the hand's own motion since sensing (the palm's and
            the displacement's, to the full return's configuration) has
            carried those corners.
        finger_return_ramp_time: the fast return's rate may rise above the
            finger_return_tip_speed rate by the angle still to go over this
            time, up to finger_return_speed and the model's velocity limit,
            s (0: no rise), and only as far as the tactile planes clear the
            corners the joint moves (finger_return_clearance).
        finger_return_clearance: the margin, m, by which a corner must be
            in front of a tangent plane sensed at the last probe before the
            return speeds up for it (covers how far the sensed centroid lies
            inside the object, and normal error); a joint moves its corners
            by at most half the rest a tick.
        assume_convex: whether the fast return may take the object to lie
            behind the tangent plane of every contact it sensed (true of a
            convex object: the cylinder, a box, a sphere, a capsule); off,
            the return runs at its base rate throughout (for a non-convex
            object, where a plane a contact sensed does not bound it).
    """

    # The numbers are the project's [ours]; docs/tuning.md tells what each
    # was chosen on, and docs/method.md the principles of the search's.
    period: float = 0.01
    contact_force_threshold: float = 0.05
    # "A small amount" [paper section 3]: R/5, a turn of 0.2 rad of the
    # local-sphere model's normal per probe (docs/method.md, "Step").
    step_size: float = 0.01
    assumed_radius: float = 0.05
    moment_length: float | None = None
    backtrack_shrink: float = 0.5
    min_step_scale: float = 0.125
    max_reacquire: int = 2
    # The palm's lift only has to break contact (the pads sink about 1 mm),
    # with room for a displacement along the surface; the hand opens fully,
    # so that every probe closes the fingers afresh.
    lift_distance: float = 0.006
    finger_lift: float = 1.5
    palm_speed: float = 0.04
    # Joints close at 4 rad/s, or slower so that no tactile corner moves
    # faster than 0.15 m/s: the guard sees a touch a tick late.
    finger_speed: float = 4.0
    finger_tip_speed: float = 0.15
    joint_limit_margin: float = 0.01
    damping: float = 0.01
    rate_gain: float = 10.0
    lift_rate_gain: float = 25.0
    motion_tolerance: float = 0.001
    # A motion that gains on its target at under a tenth of the speed its
    # bounds allow is creeping, not progressing (docs/method.md, "Step").
    stall_share: float = 0.1
    max_phase_time: float = 1.5
    palm_close_time: float = 0.6
    # Re-acquisition: the palm comes back fast over its measured gap less
    # 3 mm; the hand joints return through their opening but for the last
    # 6 mm of their fastest corner's travel plus how far the hand's own
    # motion has carried it, at 0.3 m/s a corner, faster where the sensed
    # tangent planes clear the corners (docs/tuning.md).
    palm_return_speed: float = 0.06
    palm_slow_zone: float = 0.003
    finger_return_speed: float = 12.0
    finger_return_tip_speed: float = 0.3
    finger_slow_zone: float = 0.006
    finger_return_ramp_time: float = 0.03
    finger_return_clearance: float = 0.004
    # The lift need only clear: it ends within 2 mm of its 6 mm once the
    # hand has opened (away from the object, at the velocity limit).
    lift_tolerance: float = 0.002
    finger_open_speed: float = 12.0
    # The plant's solver adds a joint's limit constraint only near the
    # limit, so a light joint next to its limit is struck past it: the hand
    # is opened (and never commanded) nearer than this to its open limits.
    finger_open_margin: float = 0.05
    finger_open_ramp_time: float = 0.015
    assume_convex: bool = True
