"""Where the package's models are: the folder holding models/package.xml,
addressed as `package://drake_wbgrasp/...` (`scene.make_parser`,
`object_files.resolve_url`)."""

from __future__ import annotations

from pathlib import Path


def models_dir() -> Path:
    """The folder holding package.xml: installed package first, then source."""
    here = Path(__file__).resolve().parents[1]  # the package folder
    for candidate in (here / "models", here.parent / "models"):
        if (candidate / "package.xml").is_file():
            return candidate
    raise FileNotFoundError(
        f"models: package.xml not found beside {here}: reinstall drake_wbgrasp")
