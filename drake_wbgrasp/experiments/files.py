"""Writing a file so that no reader and no kill ever meets half of it."""

from __future__ import annotations

import os
from pathlib import Path


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, durable: bool = False) -> None:
    """Writes a file through a temporary file in the same folder and os.replace.

    Readers see the old file or the new one, never a part; a process killed
    mid-write leaves at most a hidden `.<name>.tmp-<pid>` file beside it.

    Args:
        path: the file to write.
        data: its new content.
        durable: also fsync the file before the rename, so that the new content
            survives a crash of the machine, not only of the process.
    """
    path = Path(path)
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(temporary, "wb") as stream:
            stream.write(data)
            if durable:
                stream.flush()
                os.fsync(stream.fileno())
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


def atomic_write_text(path: str | os.PathLike, text: str, *, durable: bool = False) -> None:
    """Writes UTF-8 text atomically (see atomic_write_bytes)."""
    atomic_write_bytes(path, text.encode("utf-8"), durable=durable)


def is_temporary(name: str) -> bool:
    """Whether a file name is one of atomic_write_bytes's temporaries."""
    return name.startswith(".") and ".tmp-" in name


def remove_temporaries(*folders: Path) -> None:
    """Removes what an atomic write killed midway left (`.<name>.tmp-<pid>`)."""
    for folder in folders:
        for path in folder.iterdir():
            if is_temporary(path.name) and path.is_file():
                path.unlink(missing_ok=True)
