"""The one decorator every compiled kernel of lab.sim uses: numba's ``njit`` with a disk cache
that follows the source of the whole package.

Numba's own ``cache=True`` checks a cached kernel against the file that defines it only: a
kernel that calls (inlines) a function from another file, or reads another module's constant
(numba freezes globals at compile time), keeps running the old compiled code after that other
file is edited — until someone deletes ``__pycache__/*.nb?``. Here every kernel's cache entry
is stamped instead with ``SOURCE_STAMP``, a hash of every ``.py`` file of lab.sim: editing any
of them makes every cached kernel stale, and numba recompiles and overwrites it on first use.
A cold compile of the whole simulator costs a few seconds, once per edit; an edit to a file
without kernels (say ``env.py``) pays it too, the price of a rule that cannot miss a callee.

The cache lives where numba puts it (``__pycache__`` beside the source, ``NUMBA_CACHE_DIR``
when set — the test suite sets a fresh one — or the user's cache directory when the package
is read-only). ``tests/sim/test_jit_cache.py`` edits a callee in a copy of the package and
checks that the caller sees it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from numba import njit
from numba.core.caching import CompileResultCacheImpl, FunctionCache

PACKAGE_DIR = Path(__file__).resolve().parent

# error_model "numpy": division by zero gives inf/nan as in numpy, no Python exception path;
# nogil: batched envs may be stepped from threads (lab.server's evaluation fan-out).
JIT_OPTIONS: dict[str, Any] = {"error_model": "numpy", "nogil": True}


def source_stamp(package_dir: Path = PACKAGE_DIR) -> str:
    """SHA-256 over the relative path and bytes of every ``.py`` file under ``package_dir``."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.rglob("*.py")):
        digest.update(path.relative_to(package_dir).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


SOURCE_STAMP = source_stamp()


class _StampedLocator:
    """Numba's chosen cache locator with one change: the source stamp is ``SOURCE_STAMP``.

    Numba compares the stamp stored in a kernel's cache index with the locator's; a mismatch
    is a cache miss, after which the fresh compile overwrites the index.
    """

    def __init__(self, inner: Any) -> None:
        self._inner = inner

    def get_source_stamp(self) -> str:
        return SOURCE_STAMP

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


class _PackageCacheImpl(CompileResultCacheImpl):
    """Numba's function-cache implementation behind a ``_StampedLocator``."""

    def __init__(self, py_func: Callable) -> None:
        super().__init__(py_func)
        self._locator = _StampedLocator(self._locator)


class PackageCache(FunctionCache):
    """A numba function cache invalidated by any edit to lab.sim's source."""

    _impl_class = _PackageCacheImpl


def kernel(func: Callable) -> Any:
    """Compile ``func`` with numba (``JIT_OPTIONS``), cached on disk under ``SOURCE_STAMP``."""
    dispatcher = njit(**JIT_OPTIONS)(func)
    # What numba's enable_caching() does for cache=True, with the package-wide stamp.
    dispatcher._cache = PackageCache(func)
    return dispatcher
