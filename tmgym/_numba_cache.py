"""Point numba's on-disk cache at a folder keyed by the hash of tmgym's compiled sources.

numba invalidates a cached function only when *its own* file changes, not when a function it
calls (and inlined) changes in another file, so an edit to a gravity kernel could leave a stale
engine in the cache. Keying the cache folder on all kernel sources makes every edit or upgrade
compile afresh once, and every later process load the compiled code from disk.

numba's own locator also files each function under a hash of its *absolute* folder, so every
checkout, clone or virtual environment of the same sources would compile again. A small locator
(numba's documented ``_CacheLocator`` interface) files tmgym's functions by their path inside the
package instead, with the file's content as freshness stamp; numba's default applies elsewhere.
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


def _install_locator(folder: Path) -> bool:
    """Put :class:`PackageLocator` first in numba's locator list; False if numba lacks the hook."""
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover
        return False
    base = getattr(caching, "_CacheLocator", None) or getattr(caching, "CacheLocator", None)
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    if base is None or impl is None or not hasattr(impl, "_locator_classes"):
        return False

    class PackageLocator(base):
        """Files tmgym's compiled functions by their path inside the package."""

        def __init__(self, py_func, py_file: str):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            rel = Path(py_file).resolve().parent.relative_to(_PACKAGE)
            self._cache_path = str(folder / "tmgym" / rel)

        def get_cache_path(self) -> str:
            return self._cache_path

        def get_source_stamp(self) -> str:
            return hashlib.sha256(Path(self._py_file).read_bytes()).hexdigest()

        def get_disambiguator(self) -> str:
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file: str):
            try:
                Path(py_file).resolve().relative_to(_PACKAGE)
            except (ValueError, OSError):
                return None
            self = cls(py_func, py_file)
            try:
                self.ensure_cache_path()
            except OSError:
                return None
            return self

    impl._locator_classes = [c for c in impl._locator_classes if c.__name__ != "PackageLocator"]
    impl._locator_classes.insert(0, PackageLocator)
    return True


def configure() -> Path:
    """Set numba's cache folder (unless the user set NUMBA_CACHE_DIR) and return it."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    parent = Path(os.environ.get("TMGYM_NUMBA_CACHE", Path.home() / ".cache" / "tmgym" / "numba"))
    folder = parent / sources_hash()
    folder.mkdir(parents=True, exist_ok=True)
    numba.config.CACHE_DIR = str(folder)
    _install_locator(folder)
    return folder


CACHE_DIR = configure()
