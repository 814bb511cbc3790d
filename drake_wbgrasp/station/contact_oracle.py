"""The kinematic world's touch: what a tactile guard would feel at a
configuration of the mechanism, and the guarded motion that finds where a
straight joint-space segment first touches the object.

[paper section 5] "In simulating contact with graspable objects, we assume
that position and surface normal information is available at each contact
point." The world answers, for a candidate configuration, per tactile region
whether it is clear, touching (signed distance in [0, contact_distance]) or
inside the object, and for a touching region the nearest point on the
object's surface and the surface's inward normal there. Distances stay in
the world: the controller sees only touch, points and normals.

Contact is found by signed-distance queries on Drake's SceneGraph
(`QueryObject.ComputeSignedDistancePairwiseClosestPoints`, robot geometry
against the object within a search radius); the point is the query's witness
on the object, projected on the exact surface, and the normal is the exact
surface's there (`object_geometry`: the query's closest-point direction is
up to 0.4 degrees off on a box-cylinder pair, measured). docs/kinematic.md
gives the rules and the sources of the numbers (GraspIt!'s contact threshold
and its bisection).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_wbgrasp.station.corner_bounds import corner_bounds
from drake_wbgrasp.station.kinematics import ActuatedKinematics, coupling_from_sdf
from drake_wbgrasp.station.robots import scene_kwargs
from drake_wbgrasp.station.scene import populate_scene
from drake_wbgrasp.station.touch import QUERY_MARGIN, Reading, Touch, TouchReader

#: [ours] A guarded motion's search for the contact band stops after this
#: many guesses (halvings alone would take a step to 1e-12 of itself).
MAX_BISECTIONS = 40
#: [ours] A touching geometry whose distance shrinks by more than this in an
#: increment is pressed toward the object, m (round-off of the query).
PRESS_ROUNDOFF = 1e-9
#: [ours] The signed-distance query's search radius, m: geometry farther
#: than this counts as this far (an increment may move its corners half
#: of it).
SEARCH_RADIUS = 0.1
#: [ours] The arm's part of a corner's travel along a straight joint-space
#: segment is bounded from the palm's twist at the segment's start (first
#: order); this margin covers the twist's change along the segment.
ARM_MARGIN = 1.25


@dataclasses.dataclass(frozen=True)
class Advance:
    """Where a guarded segment stopped.

    Attributes:
        fraction: how far along the segment it got, in [0, 1].
        qa: the actuated configuration reached (never inside the object).
        touch: what is felt there.
        stopped: it stopped short of the segment's end (a new touch of a
            watched region, or robot geometry that would go inside).
        collided: it stopped because geometry would have gone inside.
        checks: configurations the world checked on the way.
        stoppers: (G,) what stopped it: the robot geometry that would have
            gone inside, or the watched regions that newly touched (the
            tactile regions first, then the robot's other geometry, as
            `ContactOracle.moved_by`'s columns).
    """

    fraction: float
    qa: np.ndarray
    touch: Touch
    stopped: bool
    collided: bool
    checks: int
    stoppers: np.ndarray


class ContactOracle:
    """Touch and guarded motion in the kinematic world.

    It keeps a world of its own, for speed: the scenario's robot and object
    in a SceneGraph posed by `MultibodyPositionToGeometryPose` from a fixed
    input (a candidate configuration costs a write and the poses' update).

    Args:
        scenario: the run's scenario (its model, object and world).
    """

    def __init__(self, scenario):
        from pydrake.geometry import SceneGraph
        from pydrake.multibody.plant import ApplyMultibodyPlantConfig, MultibodyPlant
        from pydrake.systems.framework import DiagramBuilder
        from pydrake.systems.rendering import MultibodyPositionToGeometryPose

        builder = DiagramBuilder()
        scene_graph = builder.AddSystem(SceneGraph())
        plant = MultibodyPlant(scenario.plant_config.time_step)
        ApplyMultibodyPlantConfig(scenario.plant_config, plant)
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        scene = populate_scene(plant, scene_graph, scenario, **scene_kwargs(scenario))
        to_pose = builder.AddSystem(MultibodyPositionToGeometryPose(plant))
        builder.Connect(to_pose.get_output_port(),
                        scene_graph.get_source_pose_port(plant.get_source_id()))
        self._diagram = builder.Build()  # holds the systems; `scene` the plant
        self._scene = scene
        context = self._diagram.CreateDefaultContext()
        self._input = to_pose.get_input_port().FixValue(
            to_pose.GetMyMutableContextFromRoot(context), np.zeros(plant.num_positions()))
        self._query_port = scene_graph.get_query_output_port()
        self._query_context = scene_graph.GetMyContextFromRoot(context)
        self._context = context
        with open(scene.model_path) as model:
            self._kin = ActuatedKinematics(plant, scene.robot, coupling_from_sdf(model.read()))
        self.config = scenario.world
        self.region_names = scene.spec.tactile_regions
        self.reader = TouchReader(scene, self.region_names, scenario.world.contact_distance,
                                  scenario.object)
        self._geometries = self.reader.geometries
        self._regions = self.reader.regions
        #: Pairs beyond this are far: an increment may move their corners
        #: half of it.
        self._search_radius = SEARCH_RADIUS
        self._plant_context = plant.CreateDefaultContext()
        self._levers, self._arms, self._reach, self._palm_frames, self._side = corner_bounds(
            scene, self._kin, self._geometries)
        self._moved_by = self._levers > 0.0
        for s, arm in enumerate(self._arms):
            self._moved_by |= arm[:, None] & ((self._reach > 0.0) & (self._side == s))
        #: Configurations checked so far (the cost counter), and the least
        #: signed distance of any configuration a motion ended in, m.
        self.checks = 0
        self.least_distance = math.inf
        self._last = None  # (qa, reading) of the last reading

    @property
    def moved_by(self) -> np.ndarray:
        """(J, G) bool: actuated joint j moves robot geometry g (the tactile
        regions first, then the robot's other geometry)."""
        return self._moved_by

    def lever(self, joint: int, region: int) -> float:
        """The bound on how fast a region's corners move per unit rate of an
        actuated joint, m/rad (`corner_bounds`; 0 for the arm's joints)."""
        return float(self._levers[joint, region])

    # ------------------------------------------------------------ reading
    def _read(self, qa: np.ndarray, base: Reading | None = None,
              moving: list[int] | None = None, travel=0.0) -> Reading:
        """The signed distances of the robot geometry at qa, pair by pair
        (measured far cheaper near the object than one query of every pair
        within a radius: the poses' update costs most, then each pair a few
        microseconds). Without `base`, every geometry's; with `base` (a
        reading of the segment's start), the `moving` geometries' alone (a
        list of their indices), and
        for the others their distance in `base` less `travel` (how far they
        can have moved since: a lower bound, which is all the guards use of
        a geometry that cannot have reached the object). The last reading
        is kept: a motion that starts where the last one ended reads nothing
        again."""
        qa = np.asarray(qa, dtype=float)
        last = self._last
        if last is not None and (last[0] == qa).all():
            return last[1]
        self.checks += 1
        self._input.GetMutableData().set_value(self._kin.full_positions(qa))
        reading = self.reader.reading(self._query_port.Eval(self._query_context), base, moving,
                                      travel)
        self._last = (qa.copy(), reading)
        return reading

    def feel(self, qa: np.ndarray) -> Touch:
        """What the regions feel at actuated configuration qa."""
        return self.reader.touch(self._read(qa))

    # ------------------------------------------------------ guarded motion
    def advance(self, qa0: np.ndarray, qa1: np.ndarray, *, watch: np.ndarray | None = None,
                tolerate: np.ndarray | None = None) -> Advance:
        """Moves the mechanism along the straight joint-space segment qa0 ->
        qa1 until its end, a new touch of a watched region, or robot
        geometry that would go inside the object.

        Increments: no corner of a clear geometry moves along its path more
        than its clearance (none reaches the object between two checks),
        but at least min_corner_travel; a touching one's at most
        max_corner_travel (under half the thinnest region). An increment
        that ends with geometry inside is taken back (`_converge`) until
        that geometry is within contact_tolerance (GraspIt!'s rule), or not
        taken if that geometry touched already, nor is one that presses a
        touching geometry nearer; one where a watched region newly touches
        stops there.

        Args:
            qa0, qa1: the segment's ends (actuated, rad); qa0 not inside.
            watch: (R,) regions whose new touch stops the motion (None:
                none; the motion stops only where it would go inside).
            tolerate: (R,) regions that may go inside the object during the
                segment (a caller that takes them out again: the pivot's
                pad, the wrap's rolling segment); None: none.

        Returns:
            Where it stopped (`Advance`).
        """
        watch, tolerated = self._masks(watch, tolerate)
        free = ~tolerated
        start = self.checks
        qa0 = np.asarray(qa0, dtype=float)
        delta = np.asarray(qa1, dtype=float) - qa0
        speed = self._corner_speeds(qa0, delta)
        here = self._read(qa0)
        touched0 = self._touching(here)
        moving = self._moving(here, speed)
        indices = moving.nonzero()[0].tolist()
        speed_moving = speed[moving]
        fresh = watch & ~touched0  # regions whose touch would be new
        contact_distance = self.config.contact_distance

        def point(u):
            return qa0 + u * delta

        def read(u):
            return self._read(point(u), here0, indices, speed * u)

        here0 = here

        # Nothing that moves can reach the object: the whole segment is clear.
        t = 0.0 if indices else 1.0
        for _ in range(100 * self.config.max_iterations):
            if t >= 1.0:
                break
            step = min(1.0 - t, float(
                (self._allowed_of(here.distances[moving]) / speed_moving).min()))
            there = read(t + step)
            event = self._event_of(there.distances, free, fresh)
            if event == "inside":
                stoppers = (there.distances < QUERY_MARGIN) & free
                if (here.distances[stoppers] <= contact_distance).all():
                    # What would go in touches already: the motion ends here.
                    return self._finish(point(t), here, t, True, True, start, stoppers)
                t, here, stoppers = self._converge(read, (t, here), (t + step, there), watch,
                                                   touched0, tolerated)
                return self._finish(point(t), here, t, True, True, start, stoppers)
            d_here = here.distances
            pressed = (d_here <= contact_distance) & free & (
                there.distances < d_here - PRESS_ROUNDOFF)
            if pressed.any():
                # A touching geometry would be pressed toward the object:
                # the motion ends where it touched.
                return self._finish(point(t), here, t, True, True, start, pressed)
            t, here = t + step, there
            if event == "touch":
                return self._finish(point(t), here, t, True, False, start,
                                    self._new_touches(here, watch, touched0))
        if t >= 1.0 and not indices:
            here = self._read(point(1.0), here0, indices, speed)
        return self._finish(point(min(t, 1.0)), here, min(t, 1.0), t < 1.0, False, start)

    def _masks(self, watch, tolerate) -> tuple[np.ndarray, np.ndarray]:
        """(R,) watched regions and (G,) tolerated geometry, as arrays."""
        R = self._regions
        watch = np.zeros(R, dtype=bool) if watch is None else np.asarray(watch, dtype=bool)
        tolerated = np.zeros(len(self._geometries), dtype=bool)
        if tolerate is not None:
            tolerated[:R] = tolerate
        return watch, tolerated

    def withdraw(self, qa_in: np.ndarray, qa_out: np.ndarray) -> Advance:
        """From qa_in, where robot geometry is inside the object, toward
        qa_out: the first configuration on the segment where nothing is
        inside, the geometry that was inside within contact_tolerance of the
        object (`_converge`). If qa_out is inside too, it is returned as it
        is (`Advance.touch.blocked` tells; the caller undoes its move).
        """
        start = self.checks
        qa_in = np.asarray(qa_in, dtype=float)
        delta = np.asarray(qa_out, dtype=float) - qa_in
        base = self._read(qa_in)
        speed = self._corner_speeds(qa_in, delta)
        moving = self._moving(base, speed).nonzero()[0].tolist()

        def read(u):
            return self._read(qa_in + u * delta, base, moving, speed * u)

        out = read(1.0)
        if np.any(out.distances < QUERY_MARGIN):
            return self._finish(qa_in + delta, out, 1.0, False, True, start)
        nothing = np.zeros(self._regions, dtype=bool)
        t, reading, _ = self._converge(read, (1.0, out), (0.0, base), nothing, nothing,
                                       np.zeros(len(self._geometries), dtype=bool))
        return self._finish(qa_in + t * delta, reading, t, True, False, start)

    def _converge(self, read, clear, inside, watch, touched0, tolerated):
        """Between a clear end and one where geometry is inside (each (t,
        reading; `read(t)` reads the segment at t), the clear configuration
        nearest the inside end where the geometry that goes inside (the
        stoppers) lies within
        contact_tolerance of the object, or a watched region newly touches.

        A bracketing search on the stoppers' least signed distance: the
        secant's guess at half the tolerance (with the Illinois rule that
        halves a retained end's value, and never within 1 % of an end);
        every guess is checked, and the bracket never lets a configuration
        with geometry inside be the answer.

        Returns:
            (t, reading, stoppers) of the answer (the clear end as it was if
            the search does not converge in MAX_BISECTIONS); stoppers (G,):
            the geometry that went inside (or the watched regions that
            touched).
        """
        target = 0.5 * (QUERY_MARGIN + self.config.contact_tolerance)
        (tc, rc), (ti, ri) = clear, inside
        stoppers = (ri.distances < QUERY_MARGIN) & ~tolerated
        gc, gi = float(rc.distances[stoppers].min()), float(ri.distances[stoppers].min())
        kept = 0  # +1: the clear end was kept last time, -1: the inside end
        for _ in range(MAX_BISECTIONS):
            fraction = (gc - target) / (gc - gi) if math.isfinite(gc) and gc > gi else 0.5
            fraction = min(max(fraction, 0.01), 0.99)
            t = tc + fraction * (ti - tc)
            reading = read(t)
            event = self._event(reading, watch, touched0, tolerated)
            if event == "inside":
                ti, ri = t, reading
                stoppers = (reading.distances < QUERY_MARGIN) & ~tolerated
                gi = float(reading.distances[stoppers].min())
                gc = float(rc.distances[stoppers].min())
                gc, kept = (0.5 * gc, 1) if kept == 1 else (gc, 1)
                continue
            tc, rc = t, reading
            if event == "touch":
                stoppers = self._new_touches(reading, watch, touched0)
                break
            g = float(reading.distances[stoppers].min())
            if g <= self.config.contact_tolerance:
                break
            gc = g
            gi, kept = (0.5 * gi, -1) if kept == -1 else (gi, -1)
        return tc, rc, stoppers

    def _moving(self, start: Reading, speed: np.ndarray) -> np.ndarray:
        """(G,) the geometries a segment must read: those it moves by more
        than their clearance less the contact distance at its start (the
        others cannot come within the contact distance on it)."""
        return (speed > 0.0) & (speed >= start.distances - self.config.contact_distance)

    def _corner_speeds(self, qa0: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """(G,) a bound on how far each robot geometry's corners move along
        qa0 + t delta per unit t, m: each hand joint's rate times its
        configuration-free lever bound (`corner_bounds`), plus the arm's
        part from the palm's twist at qa0 (its speed plus its turn rate
        times the geometry's reach from the palm), times ARM_MARGIN."""
        speed = np.abs(delta) @ self._levers
        placed = False
        for s, (arm, frame) in enumerate(zip(self._arms, self._palm_frames, strict=True)):
            if not np.any(delta[arm]):
                continue
            plant = self._kin.plant
            if not placed:
                plant.SetPositions(self._plant_context, self._kin.robot,
                                   self._kin.full_positions(qa0))
                placed = True
            twist = self._kin.frame_jacobian(self._plant_context, frame) @ np.where(
                arm, delta, 0.0)
            arm_speed = ARM_MARGIN * (np.linalg.norm(twist[3:])
                                      + np.linalg.norm(twist[:3]) * self._reach)
            # One hand: every geometry, as before; several: the arm's own.
            speed = speed + (arm_speed if len(self._arms) == 1
                             else np.where(self._side == s, arm_speed, 0.0))
        return speed

    def _allowed(self, reading: Reading) -> np.ndarray:
        """(G,) how far each geometry's corners may move in the next
        increment, m: its clearance (the search radius beyond it), at least
        min_corner_travel; max_corner_travel for geometry touching (or
        tolerated inside). The bound on the travel is on the corners' paths
        (`_corner_speeds`), and no point of a box moves farther than its
        farthest-moving corner: a geometry that travels less than its
        clearance cannot reach the object on the way."""
        return self._allowed_of(reading.distances)

    def _allowed_of(self, distances: np.ndarray) -> np.ndarray:
        """`_allowed` of an array of signed distances, elementwise."""
        config = self.config
        clearance = np.minimum(distances, self._search_radius)
        return np.where(clearance > config.contact_distance,
                        np.maximum(clearance, config.min_corner_travel),
                        config.max_corner_travel)

    def _touching(self, reading: Reading) -> np.ndarray:
        d = reading.distances[:self._regions]
        return (d >= QUERY_MARGIN) & (d <= self.config.contact_distance)

    def _new_touches(self, reading: Reading, watch, touched0) -> np.ndarray:
        found = np.zeros(len(self._geometries), dtype=bool)
        found[:self._regions] = watch & self._touching(reading) & ~touched0
        return found

    def _event(self, reading: Reading, watch, touched0, tolerated) -> str | None:
        return self._event_of(reading.distances, ~tolerated, watch & ~touched0)

    def _event_of(self, d: np.ndarray, free: np.ndarray, fresh: np.ndarray) -> str | None:
        """"inside" if geometry not tolerated (`free`) is inside, "touch" if
        a region in `fresh` (watched, not touching at the start) touches,
        else None."""
        if ((d < QUERY_MARGIN) & free).any():
            return "inside"
        d = d[:self._regions]
        if (fresh & (d >= QUERY_MARGIN) & (d <= self.config.contact_distance)).any():
            return "touch"
        return None

    def _finish(self, qa, reading: Reading, t: float, stopped: bool, collided: bool,
                start: int, stoppers: np.ndarray | None = None) -> Advance:
        touch = self.reader.touch(reading)
        if not touch.blocked:
            self.least_distance = min(self.least_distance, float(reading.distances.min()))
        if stoppers is None:
            stoppers = np.zeros(len(self._geometries), dtype=bool)
        return Advance(fraction=float(t), qa=np.asarray(qa, dtype=float), touch=touch,
                       stopped=stopped, collided=collided, checks=self.checks - start,
                       stoppers=stoppers)

