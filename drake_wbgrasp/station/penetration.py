"""How deep the robot reaches into the object: the physics watch of the
trials (`logger.ProbeLogger`) and of the hold test.

The scene graph's point pairs say which robot geometry overlaps the object
and bound how deep (a pair's penetration depth is at least the depth of the
deepest point of one shape inside the other; for a mesh Drake takes its
convex hull, which contains it, so the bound holds there too). A pair whose
reported depth is a new deepest is measured again exactly from the true
object (`object_geometry.box_depth`): every robot geometry is a box.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box

from drake_wbgrasp.station.object_geometry import object_geometry


class ObjectPenetration:
    """The exact depth of a robot box into the object, per point pair.

    Args:
        object_id: the object's collision GeometryId.
        config: the scenario's object (`objects.ObjectConfig`).
    """

    def __init__(self, object_id, config):
        self._object_id = object_id
        self._geometry = object_geometry(config)
        # (id_A, id_B) -> () or (box id, its half extents)
        self._kinds: dict = {}

    def _kind(self, query, pair):
        key = (pair.id_A, pair.id_B)
        kind = self._kinds.get(key)
        if kind is None:
            kind = ()
            if self._object_id in key:
                other = pair.id_B if pair.id_A == self._object_id else pair.id_A
                shape = query.inspector().GetShape(other)
                if isinstance(shape, Box):
                    kind = (other, 0.5 * np.asarray(shape.size()))
            self._kinds[key] = kind
        return kind

    def depth(self, query, pair) -> float:
        """How deep the pair's robot box reaches into the object, m (exact);
        a pair that is not a box against the object: its reported depth."""
        kind = self._kind(query, pair)
        if not kind:
            return pair.depth
        box_id, half = kind
        return self._geometry.box_depth(query.GetPoseInWorld(box_id), half,
                                        query.GetPoseInWorld(self._object_id))

    def deepest(self, query, pairs, floor: float = 0.0) -> float:
        """The deepest of `pairs` (point pairs of `query`) and `floor`, m:
        only a pair reported deeper than the deepest so far is measured."""
        depth = floor
        for pair in pairs:
            if pair.depth > depth:
                depth = max(depth, self.depth(query, pair))
        return depth
