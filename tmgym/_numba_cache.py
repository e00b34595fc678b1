"""Point numba's on-disk cache at a folder keyed by the hash of tmgym's compiled sources.

numba invalidates a cached function only when *its own* file changes, not when a function it
calls (and inlined) changes in another file, so an edit to a gravity kernel could leave a stale
engine in the cache. Keying the cache folder on all kernel sources makes every edit, upgrade or
checkout compile afresh once, and every later process load the compiled code from disk.
Set ``TMGYM_NUMBA_CACHE`` to choose the parent folder (default ``~/.cache/tmgym/numba``).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

_PACKAGE = Path(__file__).resolve().parent


def sources_hash() -> str:
    """SHA-256 (first 16 hex digits) of the package's compiled sources, with numba's version.

    A compiled source is any .py file that imports numba.
    """
    digest = hashlib.sha256(numba.__version__.encode())
    for path in sorted(_PACKAGE.rglob("*.py")):
        text = path.read_bytes()
        if b"numba" in text and path.name != "_numba_cache.py":
            digest.update(str(path.relative_to(_PACKAGE)).encode())
            digest.update(text)
    return digest.hexdigest()[:16]


def configure() -> Path:
    """Set numba's cache folder (unless the user set NUMBA_CACHE_DIR) and return it."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    parent = Path(os.environ.get("TMGYM_NUMBA_CACHE", Path.home() / ".cache" / "tmgym" / "numba"))
    folder = parent / sources_hash()
    folder.mkdir(parents=True, exist_ok=True)
    numba.config.CACHE_DIR = str(folder)
    return folder


CACHE_DIR = configure()
