"""Writes the project's two mesh objects, models/meshes/handrail.obj and
models/meshes/drill_handle.obj (models/meshes/README.md says what they are).

The OBJ files are committed; this script is how they were made:

    python tools/generate_meshes.py

Each is a loft: rings of a cross-section at heights along the mesh frame's
z (the object's axis, as a cylinder's), closed by flat end caps (a fan about
the cap's centre), faces counter-clockwise seen from outside. Metres.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np

OUT_DIR = Path(__file__).resolve().parent.parent / "models" / "meshes"

# [ours, after the EVA handrail the ICRA 2003 Robonaut grasped: about
# 2.5 cm x 1.6 cm in section; not traced to an ISS drawing] A rounded
# rectangle 2.5 cm across (y) by 1.6 cm (x), 4 mm corner radius, 30 cm long
# (as long as the default cylinder); its section 72 points evenly spaced
# (about 1 mm), a ring every 5 mm (small triangles keep the nearest-point
# queries of the physics checks cheap).
HANDRAIL_WIDTH, HANDRAIL_HEIGHT, HANDRAIL_CORNER = 0.025, 0.016, 0.004
HANDRAIL_LENGTH, HANDRAIL_RINGS, HANDRAIL_CORNER_SEGMENTS = 0.30, 61, 24
HANDRAIL_SEGMENTS = 72

# [ours, sized to a hand like a cordless drill's grip; not traced to a
# product drawing] An elliptical grip 4.4 cm deep (x) by 3.4 cm across (y)
# at its base, 12 cm long; it tapers 5 % toward its +z end and bulges 8 % at
# 1 cm below its middle; three finger grooves 1.5 mm deep, 2.2 cm apart, run
# round its front (+x) half. The grooves make it non-convex.
HANDLE_DEPTH, HANDLE_WIDTH, HANDLE_LENGTH = 0.044, 0.034, 0.12
HANDLE_TAPER, HANDLE_BULGE, HANDLE_BULGE_AT = 0.05, 0.08, -0.01
GROOVE_DEPTH, GROOVE_PERIOD, GROOVES = 0.0015, 0.022, 3
HANDLE_RINGS, HANDLE_SEGMENTS = 49, 48


def loft(rings: list[np.ndarray], heights: list[float], cap_rings: int = 4
         ) -> tuple[np.ndarray, list]:
    """(vertices, triangles) of a closed loft: rings[i] (n, 2) is the
    cross-section at heights[i], counter-clockwise seen from +z; each end
    cap is `cap_rings` shrinking copies of its end ring about the ring's
    centre and the centre (small triangles, no long fan)."""
    n = len(rings[0])
    sections = [np.column_stack([ring, np.full(n, z)]) for ring, z in zip(rings, heights)]
    caps = []
    for ring, z in ((rings[0], heights[0]), (rings[-1], heights[-1])):
        centre = ring.mean(axis=0)
        shrunk = [centre + (ring - centre) * (1.0 - k / cap_rings)
                  for k in range(1, cap_rings)]
        caps.append([np.column_stack([r, np.full(n, z)]) for r in shrunk]
                    + [np.array([[*centre, z]])])
    vertices = np.concatenate(sections + caps[0] + caps[1])
    triangles = []

    def band(i0: int, i1: int) -> None:  # ring at index i0 to ring at i1, both n long
        for j in range(n):
            a, b = i0 + j, i0 + (j + 1) % n
            c, d = i1 + (j + 1) % n, i1 + j
            triangles.extend([(a, b, c), (a, c, d)])

    for i in range(len(rings) - 1):
        band(i * n, (i + 1) * n)
    start = len(rings) * n
    for cap, (outer, flip) in enumerate(((0, True), ((len(rings) - 1) * n, False))):
        first = start + cap * ((cap_rings - 1) * n + 1)
        inner = [outer] + [first + k * n for k in range(cap_rings - 1)]
        centre = first + (cap_rings - 1) * n
        for i0, i1 in itertools.pairwise(inner):
            for j in range(n):
                a, b = i0 + j, i0 + (j + 1) % n
                c, d = i1 + (j + 1) % n, i1 + j
                quad = [(a, c, b), (a, d, c)] if flip else [(a, b, c), (a, c, d)]
                triangles.extend(quad)
        last = inner[-1]
        for j in range(n):
            a, b = last + j, last + (j + 1) % n
            triangles.append((centre, b, a) if flip else (centre, a, b))
    return vertices, triangles


def resample(points: np.ndarray, count: int) -> np.ndarray:
    """`count` points evenly spaced by arc length along a closed polyline."""
    closed = np.vstack([points, points[:1]])
    steps = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    at = np.concatenate([[0.0], np.cumsum(steps)])
    wanted = np.arange(count) * at[-1] / count
    return np.column_stack([np.interp(wanted, at, closed[:, k]) for k in range(2)])


def handrail() -> tuple[np.ndarray, list]:
    """The handrail section: a rounded rectangle extruded along z."""
    hx, hy, r = HANDRAIL_HEIGHT / 2, HANDRAIL_WIDTH / 2, HANDRAIL_CORNER
    points = []
    for quadrant, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
        for k in range(HANDRAIL_CORNER_SEGMENTS + 1):
            angle = (quadrant + k / HANDRAIL_CORNER_SEGMENTS) * math.pi / 2
            points.append((sx * (hx - r) + r * math.cos(angle),
                           sy * (hy - r) + r * math.sin(angle)))
    ring = resample(np.array(points), HANDRAIL_SEGMENTS)
    heights = np.linspace(-HANDRAIL_LENGTH / 2, HANDRAIL_LENGTH / 2, HANDRAIL_RINGS)
    return loft([ring] * len(heights), list(heights))


def _handle_scale(z: float) -> float:
    half = HANDLE_LENGTH / 2
    # Concave in z (a bulge less a linear taper): without the grooves the
    # grip is convex.
    return (1.0 + HANDLE_BULGE * (1.0 - ((z - HANDLE_BULGE_AT) / (1.5 * half)) ** 2)
            - HANDLE_TAPER * (z + half) / HANDLE_LENGTH)


def _groove(z: float) -> float:
    start = -GROOVES * GROOVE_PERIOD / 2
    if not start <= z <= -start:
        return 0.0
    return 0.5 * (1.0 - math.cos(2 * math.pi * (z - start) / GROOVE_PERIOD))


def drill_handle() -> tuple[np.ndarray, list]:
    """The drill-like handle: a tapered, bulged ellipse with finger grooves."""
    heights = np.linspace(-HANDLE_LENGTH / 2, HANDLE_LENGTH / 2, HANDLE_RINGS)
    angles = np.arange(HANDLE_SEGMENTS) * 2 * math.pi / HANDLE_SEGMENTS
    rings = []
    for z in heights:
        scale = _handle_scale(float(z))
        ellipse = np.column_stack([HANDLE_DEPTH / 2 * scale * np.cos(angles),
                                   HANDLE_WIDTH / 2 * scale * np.sin(angles)])
        dip = GROOVE_DEPTH * _groove(float(z)) * np.maximum(np.cos(angles), 0.0) ** 2
        rings.append(ellipse * (1.0 - dip / np.linalg.norm(ellipse, axis=1))[:, None])
    return loft(rings, list(heights))


def obj_text(title: str, vertices: np.ndarray, triangles: list) -> str:
    lines = [f"# {title}", "# Written by tools/generate_meshes.py; metres.",
             f"# {len(vertices)} vertices, {len(triangles)} triangles."]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]
    return "\n".join(lines) + "\n"


MESHES = {
    "handrail.obj": ("EVA-like handrail section (rounded rectangle, convex)", handrail),
    "drill_handle.obj": ("Drill-like handle (tapered, bulged, finger grooves; non-convex)",
                         drill_handle),
}


def main() -> None:
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    for name, (title, make) in MESHES.items():
        (OUT_DIR / name).write_text(obj_text(title, *make()), encoding="utf-8")
        print(f"wrote {OUT_DIR / name}")


if __name__ == "__main__":
    main()
