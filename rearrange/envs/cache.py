"""Files the package writes once and reuses: ``$REARRANGE_CACHE`` (default ``~/.cache/rearrange``).

Each kind has its own folder (``meshes``, ``robots``, ``shaders``), and every file is named by a hash
of its content, so a stale file is never read and parallel workers agree on the names.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path


def cache_dir(kind: str) -> Path:
    """``$REARRANGE_CACHE/<kind>`` (default ``~/.cache/rearrange/<kind>``), created if missing."""
    root = Path(os.environ.get("REARRANGE_CACHE", Path.home() / ".cache" / "rearrange")) / kind
    root.mkdir(parents=True, exist_ok=True)
    return root


def write_once(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` unless it exists, atomically: a parallel worker never reads half a file."""
    if not path.exists():
        tmp = path.with_suffix(f"{path.suffix}.{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
    return path


def write_folder_once(folder: Path, files: dict[str, str]) -> Path:
    """Write ``files`` ({relative path: text}) into ``folder`` unless it exists, atomically: the folder
    appears whole or not at all, and a process that loses the race to write it keeps the winner's."""
    if folder.is_dir():
        return folder
    tmp = folder.with_name(f"{folder.name}.{os.getpid()}.tmp")
    for name, text in files.items():
        (tmp / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp / name).write_text(text)
    try:
        os.replace(tmp, folder)
    except OSError:  # another process finished first
        shutil.rmtree(tmp, ignore_errors=True)
    return folder
