"""Simulated tactile sensing: what the paper's controller reads.

[paper section 5] "position and surface normal information is available at
each contact point". [ours] With hydroelastic contact a tactile region's
contact position is the area-weighted centroid of its contact surfaces and
its normal their area-weighted mean face normal, oriented as the force the
robot applies on the object (into the object).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import LeafSystem, ValueProducer


@dataclasses.dataclass
class _Summary:
    """One pass over the contact results: per region the number of contact
    surfaces and the force magnitude (N), (region, sign, index into the
    contact results) of each surface on a region, and the count of
    contacts on non-tactile robot geometry."""

    surfaces: np.ndarray
    force: np.ndarray
    members: tuple
    untracked: int = 0

    def __deepcopy__(self, memo):
        return _Summary(self.surfaces.copy(), self.force.copy(), self.members,
                        self.untracked)


class TactileSensor(LeafSystem):
    """Turns the plant's contact results into per-region tactile readings.

    Regions are in the order given at construction (R of them).

    Input ports:
        contact_results: the plant's ContactResults.

    Output ports:
        in_contact: R values, 1 where the region has a contact surface, else 0.
        force: R values, magnitude of the contact force on each region, N.
        position: 3R values, each region's contact position in the world
            (the area-weighted surface centroid), m; zeros where no contact.
        normal: 3R values, each region's unit contact normal in the world,
            pointing from the robot into the object; zeros where no contact.
        untracked_contacts: 1 value, the number of robot contacts on
            geometry that is not a tactile region.

    The force, in_contact and untracked outputs come from one pass over the
    contact results, kept in a cache entry that Drake recomputes only when
    the contact results change (the controller reads the force every tick,
    for its guards). Position and normal are computed only when something
    evaluates them (the controller does so at sensing, and for the palm's
    pivot during its approach); the normal is the only output that visits
    mesh faces.
    """

    def __init__(self, region_names, region_geometry: dict, robot_geometries=()):
        super().__init__()
        self.region_names = list(region_names)
        # Contacts between bodies that cannot move (`set_static_contacts`):
        # (region index, force N, area m^2, area * centroid, area * normal).
        self._static: tuple = ()
        self._index_of_geometry = {region_geometry[name]: i
                                   for i, name in enumerate(self.region_names)}
        self._robot_geometries = set(robot_geometries)
        n = len(self.region_names)
        self._contact_results = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self._summary = self.DeclareCacheEntry(
            description="per-region surface count and force; untracked count",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(
                    _Summary(np.zeros(n), np.zeros(n), ())),
                calc=self._calc_summary),
            prerequisites_of_calc={self._contact_results.ticket()})
        self.DeclareVectorOutputPort("in_contact", n, self._calc_in_contact)
        self.DeclareVectorOutputPort("force", n, self._calc_force)
        self.DeclareVectorOutputPort("position", 3 * n, self._calc_position)
        self.DeclareVectorOutputPort("normal", 3 * n, self._calc_normal)
        self.DeclareVectorOutputPort("untracked_contacts", 1, self._calc_untracked)

    def set_static_contacts(self, contacts) -> None:
        """Readings the plant's contact results cannot give, added to every
        output: contacts between two bodies neither of which can move (a
        welded object held against a chest fixed to the world). The solver
        has no velocity to constrain there, so it reports no force; the pair
        is at rest for the whole trial, so its reading is a constant,
        measured once from its contact surface (`static_contact_readings`).
        Set before any context is used.

        Args:
            contacts: (region name, force N, area m^2, centroid (3,), unit
                normal (3,) robot into object) per static contact.
        """
        self._static = tuple(
            (self.region_names.index(name), float(force), float(area),
             area * np.asarray(centroid, dtype=float), area * np.asarray(normal, dtype=float))
            for name, force, area, centroid, normal in contacts)

    def _calc_summary(self, context, value: AbstractValue) -> None:
        # Plain Python lists in the loop: indexing numpy arrays element by
        # element costs more than the pybind calls (this runs every tick).
        n = len(self.region_names)
        surfaces, force = [0] * n, [0.0] * n
        members = []
        untracked = 0
        tracked, robot = self._index_of_geometry, self._robot_geometries
        results = self._contact_results.Eval(context)
        for k in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(k)
            surface = info.contact_surface()
            # Drake's face normals point out of geometry N into M: sign +1
            # when the region is N (robot into object), -1 when it is M. M
            # is looked up first: it is the robot's box in most contacts
            # (the lesser id), and robot-robot pairs are filtered out, so
            # at most one of the two is a region.
            id_m = surface.id_M()
            index = tracked.get(id_m)
            if index is None:
                id_n = surface.id_N()
                index = tracked.get(id_n)
                if index is None:
                    if id_m in robot or id_n in robot:
                        untracked += 1
                    continue
                sign = 1.0
            else:
                sign = -1.0
            # [torque; force] in one call, as Python floats.
            _, _, _, fx, fy, fz = info.F_Ac_W().get_coeffs().tolist()
            surfaces[index] += 1
            force[index] += math.sqrt(fx * fx + fy * fy + fz * fz)
            members.append((index, sign, k))
        for index, static_force, *_ in self._static:
            surfaces[index] += 1
            force[index] += static_force
        for k in range(results.num_point_pair_contacts()):
            pair = results.point_pair_contact_info(k).point_pair()
            if (pair.id_A in robot and pair.id_A not in tracked) or (
                    pair.id_B in robot and pair.id_B not in tracked):
                untracked += 1
        value.set_value(_Summary(np.array(surfaces, dtype=float), np.array(force),
                                 tuple(members), untracked))

    def _get_summary(self, context) -> _Summary:
        return self._summary.Eval(context)

    def _calc_in_contact(self, context, output):
        output.SetFromVector((self._get_summary(context).surfaces > 0).astype(float))

    def _calc_force(self, context, output):
        output.SetFromVector(self._get_summary(context).force)

    def _calc_position(self, context, output):
        n = len(self.region_names)
        weighted = np.zeros((n, 3))
        area = np.zeros(n)
        results = self._contact_results.Eval(context)
        for index, _, k in self._get_summary(context).members:
            surface = results.hydroelastic_contact_info(k).contact_surface()
            a = surface.total_area()
            weighted[index] += a * surface.centroid()
            area[index] += a
        for index, _, a, a_centroid, _ in self._static:
            weighted[index] += a_centroid
            area[index] += a
        touching = area > 0
        weighted[touching] /= area[touching, None]
        output.SetFromVector(weighted.reshape(-1))

    def _calc_normal(self, context, output):
        n = len(self.region_names)
        summed = np.zeros((n, 3))
        results = self._contact_results.Eval(context)
        for index, sign, k in self._get_summary(context).members:
            surface = results.hydroelastic_contact_info(k).contact_surface()
            for f in range(surface.num_faces()):
                summed[index] += sign * surface.area(f) * np.asarray(surface.face_normal(f))
        for index, *_, a_normal in self._static:
            summed[index] += a_normal
        norms = np.linalg.norm(summed, axis=1)
        touching = norms > 0
        summed[touching] /= norms[touching, None]
        output.SetFromVector(summed.reshape(-1))

    def _calc_untracked(self, context, output):
        output.SetAtIndex(0, float(self._get_summary(context).untracked))

    def read(self, context) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Helper for tests and notebooks: region -> (position, normal) in contact."""
        in_contact = self.GetOutputPort("in_contact").Eval(context)
        position = self.GetOutputPort("position").Eval(context).reshape(-1, 3)
        normal = self.GetOutputPort("normal").Eval(context).reshape(-1, 3)
        return {name: (position[i].copy(), normal[i].copy())
                for i, name in enumerate(self.region_names) if in_contact[i] > 0}


def static_contact_readings(plant, plant_context, query_object, region_geometry: dict,
                            object_geometry) -> list[tuple]:
    """The contacts between the object and tactile regions that cannot move
    relative to it (both bodies welded to the world), for
    `TactileSensor.set_static_contacts`: (region, force, area, centroid,
    normal) each. The force of a hydroelastic contact at rest is the
    pressure field's integral over the contact surface along its normal
    (no relative velocity: no dissipation, no friction); the pressure is
    linear on each triangle, so its value at the centroid (the mean of its
    vertices') is exact for the triangle's integral."""
    from pydrake.geometry import HydroelasticContactRepresentation

    inspector = query_object.inspector()

    def anchored(geometry) -> bool:
        return plant.IsAnchored(plant.GetBodyFromFrameId(inspector.GetFrameId(geometry)))

    fixed = {geometry: name for name, geometry in region_geometry.items() if anchored(geometry)}
    if not fixed or not anchored(object_geometry):
        return []
    readings = []
    for surface in query_object.ComputeContactSurfaces(
            HydroelasticContactRepresentation.kTriangle):
        ids = (surface.id_M(), surface.id_N())
        if object_geometry not in ids:
            continue
        region = fixed.get(ids[0]) or fixed.get(ids[1])
        if region is None:
            continue
        # Face normals point out of N into M: robot into object when the
        # region is N.
        sign = 1.0 if fixed.get(ids[1]) == region else -1.0
        mesh, field = surface.tri_mesh_W(), surface.tri_e_MN()
        force = np.zeros(3)
        for f in range(mesh.num_triangles()):
            corners = mesh.element(f)
            pressure = np.mean([field.EvaluateAtVertex(corners.vertex(i)) for i in range(3)])
            force += sign * pressure * mesh.area(f) * np.asarray(mesh.face_normal(f))
        magnitude = float(np.linalg.norm(force))
        if magnitude <= 0.0:
            continue
        readings.append((region, magnitude, float(mesh.total_area()),
                         np.asarray(mesh.centroid()), force / magnitude))
    return readings

