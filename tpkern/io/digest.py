"""SHA-256 of what a run read or wrote: a file's bytes, or a folder's (a zarr store) files'
names and bytes in order."""
from __future__ import annotations

import hashlib
from pathlib import Path


def sha256(path) -> str:
    path = Path(path)
    digest = hashlib.sha256()
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    for file in files:
        if file != path:
            digest.update(str(file.relative_to(path)).encode())
        with open(file, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()
