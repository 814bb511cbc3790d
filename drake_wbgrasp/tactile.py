"""Simulated tactile sensing: what the paper's controller reads.

[paper section 5] "position and surface normal information is available at
each contact point". [ours] With hydroelastic contact a tactile region's
contact position is the area-weighted centroid of its contact surfaces and
its normal their area-weighted mean face normal, oriented as the force the
robot applies on the object (into the object).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import LeafSystem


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

    The normal is the only output that visits mesh faces; it is computed only
    when something evaluates it (the controller does so once per probe).
    """

    def __init__(self, region_names, region_geometry: dict, robot_geometries=()):
        super().__init__()
        self.region_names = list(region_names)
        self._index_of_geometry = {region_geometry[name]: i
                                   for i, name in enumerate(self.region_names)}
        self._robot_geometries = set(robot_geometries)
        n = len(self.region_names)
        self._contact_results = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self.DeclareVectorOutputPort("in_contact", n, self._calc_in_contact)
        self.DeclareVectorOutputPort("force", n, self._calc_force)
        self.DeclareVectorOutputPort("position", 3 * n, self._calc_position)
        self.DeclareVectorOutputPort("normal", 3 * n, self._calc_normal)
        self.DeclareVectorOutputPort("untracked_contacts", 1, self._calc_untracked)

    def _surfaces(self, context):
        """(region index, sign, info) of every hydroelastic contact on a region.

        sign is +1 when the region is geometry N of the surface (Drake's face
        normals point out of N into M: here from the robot into the object),
        -1 when it is M.
        """
        results = self._contact_results.Eval(context)
        for k in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(k)
            surface = info.contact_surface()
            index = self._index_of_geometry.get(surface.id_N())
            if index is not None:
                yield index, 1.0, info
                continue
            index = self._index_of_geometry.get(surface.id_M())
            if index is not None:
                yield index, -1.0, info

    def _calc_in_contact(self, context, output):
        value = np.zeros(len(self.region_names))
        for index, _, _ in self._surfaces(context):
            value[index] = 1.0
        output.SetFromVector(value)

    def _calc_force(self, context, output):
        value = np.zeros(len(self.region_names))
        for index, _, info in self._surfaces(context):
            value[index] += np.linalg.norm(info.F_Ac_W().translational())
        output.SetFromVector(value)

    def _calc_position(self, context, output):
        n = len(self.region_names)
        weighted = np.zeros((n, 3))
        area = np.zeros(n)
        for index, _, info in self._surfaces(context):
            surface = info.contact_surface()
            a = surface.total_area()
            weighted[index] += a * np.asarray(surface.centroid())
            area[index] += a
        touching = area > 0
        weighted[touching] /= area[touching, None]
        output.SetFromVector(weighted.reshape(-1))

    def _calc_normal(self, context, output):
        n = len(self.region_names)
        summed = np.zeros((n, 3))
        for index, sign, info in self._surfaces(context):
            surface = info.contact_surface()
            for f in range(surface.num_faces()):
                summed[index] += sign * surface.area(f) * np.asarray(surface.face_normal(f))
        norms = np.linalg.norm(summed, axis=1)
        touching = norms > 0
        summed[touching] /= norms[touching, None]
        output.SetFromVector(summed.reshape(-1))

    def _calc_untracked(self, context, output):
        results = self._contact_results.Eval(context)
        count = 0
        tracked = self._index_of_geometry
        for k in range(results.num_hydroelastic_contacts()):
            s = results.hydroelastic_contact_info(k).contact_surface()
            if (s.id_M() in self._robot_geometries and s.id_M() not in tracked) or (
                    s.id_N() in self._robot_geometries and s.id_N() not in tracked):
                count += 1
        for k in range(results.num_point_pair_contacts()):
            pair = results.point_pair_contact_info(k).point_pair()
            if (pair.id_A in self._robot_geometries and pair.id_A not in tracked) or (
                    pair.id_B in self._robot_geometries and pair.id_B not in tracked):
                count += 1
        output.SetFromVector([float(count)])

    def read(self, context) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Helper for tests and notebooks: region -> (position, normal) in contact."""
        in_contact = self.GetOutputPort("in_contact").Eval(context)
        position = self.GetOutputPort("position").Eval(context).reshape(-1, 3)
        normal = self.GetOutputPort("normal").Eval(context).reshape(-1, 3)
        return {name: (position[i].copy(), normal[i].copy())
                for i, name in enumerate(self.region_names) if in_contact[i] > 0}
