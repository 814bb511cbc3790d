"""The object's files: a mesh's URL resolved, its OBJ loaded and checked.

The scenario names a mesh by URL (`scenario.objects.Mesh`); here the world
finds the file (`package://drake_wbgrasp/...` in the installed models
folder), loads it once (`triangle_mesh.load_mesh`, cached) and says whether
it is convex.
"""

from __future__ import annotations

from pathlib import Path

from drake_wbgrasp.scenario.errors import InputError, one_line
from drake_wbgrasp.scenario.objects import Mesh


def resolve_url(url: str) -> str:
    """The file a mesh's url names (package://drake_wbgrasp/... in the
    installed models folder; other package:// and file:// URLs by Drake's
    PackageMap; anything else is a path).

    Raises:
        ValueError: a package:// URL Drake cannot resolve.
    """
    if "://" not in url:
        return url
    from pydrake.multibody.parsing import PackageMap

    from drake_wbgrasp.station.model_files import models_dir

    package_map = PackageMap()
    package_map.Add("drake_wbgrasp", str(models_dir()))
    return package_map.ResolveUrl(url)


def load_object_mesh(config: Mesh):
    """The mesh object's TriangleMesh (scaled, in O; cached).

    Raises:
        InputError: object.url names no readable file, or one that is not a
            closed, outward-wound OBJ surface mesh.
    """
    from drake_wbgrasp.station.triangle_mesh import load_mesh

    allowed = "an OBJ surface mesh file that exists and parses"
    try:
        path = resolve_url(config.url)
    except (RuntimeError, ValueError) as error:
        raise InputError("object.url", config.url, f"{allowed} ({one_line(error)})") from None
    if not Path(path).is_file():
        raise InputError("object.url", config.url, f"{allowed} (no file {path})")
    if not path.lower().endswith(".obj"):
        raise InputError("object.url", config.url, f"{allowed} (not a .obj file)")
    try:
        return load_mesh(str(Path(path).resolve()), float(config.scale))
    except (OSError, ValueError) as error:
        raise InputError("object.url", config.url, f"{allowed} ({one_line(error)})") from None


def is_convex(config) -> bool:
    """Whether the object is convex: every primitive is; a mesh when its
    volume is within 0.1 % of its convex hull's
    (`triangle_mesh.CONVEX_VOLUME_RATIO`)."""
    return not isinstance(config, Mesh) or load_object_mesh(config).is_convex


def check_object_files(config) -> None:
    """Checks that a mesh object's file exists and parses as a closed,
    outward-wound OBJ surface (nothing for a primitive).

    Raises:
        InputError: naming object.url.
    """
    if isinstance(config, Mesh):
        load_object_mesh(config)
