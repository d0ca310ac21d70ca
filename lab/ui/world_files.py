"""World files the browser may save and load: names inside the lab's worlds folder, nothing else.

A page can type anything into the editor's File box, so a name is checked before it becomes a
path: `NAME` characters only (letters, digits, ``.``, ``_``, ``-``; no ``/``, so no folders, no
``..``, no absolute path), ``.json`` added when missing, and the file itself must not be a
symlink (a link could point anywhere). Saving never replaces a file unless asked to
(``overwrite``); it writes a temp file in the folder and renames it, so a reader never sees half
a world. Loading reads at most `MAX_WORLD_BYTES` (what an upload may be, too) and reports a bad
file by its name and the first thing wrong with it — never a path outside the folder, since
none can be named.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path

from lab.sim import World, WorldError

#: The largest world file (saved, loaded or uploaded): far above the largest valid world.
MAX_WORLD_BYTES = 1_000_000
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,79}$")


def world_path(worlds_dir: Path, name: str) -> Path:
    """The file ``name`` names in ``worlds_dir`` (``.json`` added when missing), or a
    ValueError naming the File box and what a name may be."""
    name = name.strip()
    if not name.endswith(".json"):
        name += ".json"
    if not NAME.match(name) or ".." in name:
        raise ValueError(
            f"File: {name!r} is not a world name: use letters, digits, '.', '_' or '-' "
            f"(no folders); files live in {worlds_dir}/"
        )
    path = worlds_dir / name
    if path.is_symlink():
        raise ValueError(f"File: {path} is a symbolic link; the lab reads and writes plain files")
    return path


def save_world(worlds_dir: Path, name: str, world: World, overwrite: bool = False) -> Path:
    """Write ``world`` as ``worlds_dir/name`` (its name set to the file's stem); an existing
    file is replaced only with ``overwrite``."""
    path = world_path(worlds_dir, name)
    if path.exists() and not overwrite:
        raise ValueError(f"File: {path} exists; tick 'Overwrite' to replace it")
    if path.exists() and not path.is_file():
        raise ValueError(f"File: {path} is not a file")
    worlds_dir.mkdir(parents=True, exist_ok=True)
    data = World.from_dict({**world.to_dict(), "name": path.stem}).to_json() + "\n"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=worlds_dir)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_world(worlds_dir: Path, name: str) -> World:
    """The world in ``worlds_dir/name``; a missing, oversized or invalid file is a ValueError
    naming it."""
    path = world_path(worlds_dir, name)
    if not path.is_file():
        raise FileNotFoundError(f"File: no world {path.name} in {worlds_dir}/")
    with open(path, "rb") as f:
        data = f.read(MAX_WORLD_BYTES + 1)
    return parse_world(data, str(path))


def parse_world(data: bytes, what: str) -> World:
    """The world in JSON ``data`` (a file's or an upload's bytes), or a WorldError naming
    ``what``: too large, not UTF-8, or the first problem validation finds."""
    if len(data) > MAX_WORLD_BYTES:
        raise WorldError(
            f"{what}: world files are limited to {MAX_WORLD_BYTES // 1000} kB (this one is larger)"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise WorldError(f"{what}: not a JSON text file (not UTF-8)") from None
    try:  # parsed here, not by World.from_json, which takes text that is no object for a path
        return World.from_dict(json.loads(text))
    except json.JSONDecodeError as err:
        raise WorldError(f"{what}: invalid JSON ({err})") from None
    except WorldError as err:
        raise WorldError(f"{what}: {err}") from None
