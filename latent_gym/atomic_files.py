"""Writing a set of files so that readers see all of the new ones or none of them."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

Writer = Callable[[Path], None]
"""Writes one file's content to the path it is given."""


def write_files_together(writers: dict[Path, Writer]) -> None:
    """Write every file to a temporary name beside it, then rename them into place in order.

    A writer that fails (a full disk, an unwritable folder, a bad value) leaves the final names
    as they were and removes the temporaries. Put the file that readers check first (a config
    or manifest) last, so a crash between two renames is caught by a mismatch, not a torn pair.
    Temporaries carry the process id: processes writing the same file do not share one.
    """
    staged: list[tuple[Path, Path]] = []
    try:
        for path, write in writers.items():
            path = Path(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            staged.append((temporary, path))
            write(temporary)
        for temporary, path in staged:
            os.replace(temporary, path)
    except BaseException:
        for temporary, _ in staged:
            temporary.unlink(missing_ok=True)
        raise


def write_text(path: Path, text: str) -> None:
    """``text`` in ``path``, written whole or not at all."""
    write_files_together({Path(path): lambda temporary: temporary.write_text(text)})


def write_json(path: Path, document, indent: int = 1) -> None:
    """``document`` as indented JSON (and a final newline) in ``path``, written whole or not at all."""
    write_text(path, json.dumps(document, indent=indent) + "\n")


def check_writable(path: str | os.PathLike, name: str) -> None:
    """Raise an OSError naming ``name`` if file ``path`` could not be written (checked before long work)."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{name} {str(path)!r} is a folder; name a file")
    if path.exists():
        if not os.access(path, os.W_OK):
            raise PermissionError(f"{name} {str(path)!r} is not writable")
        return
    ancestor = path.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise NotADirectoryError(f"{name} {str(path)!r} cannot be written: {str(ancestor)!r} is a file, not a folder")
    if not os.access(ancestor, os.W_OK):
        raise PermissionError(f"{name} {str(path)!r} cannot be written: {str(ancestor)!r} is not writable")


def undo_new_output(path: str | os.PathLike, existed: bool) -> None:
    """Undo a run that failed before its first result: ``path`` was missing (``existed`` False,
    removed now) or an empty folder (emptied again, the folder kept)."""
    path = Path(path)
    if not path.exists():
        return
    if existed:
        for child in path.iterdir():
            shutil.rmtree(child) if child.is_dir() else child.unlink()
    else:
        shutil.rmtree(path)
