"""Suite-wide set-up: compiled kernels come from a fresh numba cache, never from a stale one.

``NUMBA_CACHE_DIR`` is set before anything imports numba (this file is loaded first), so every
kernel of this test session — and of every worker process it starts, which inherits the
variable — is compiled from the source under test into a temporary directory, removed at the
end. ``tests/sim/test_jit_cache.py`` checks that it is in use.
"""

from __future__ import annotations

import os
import shutil
import tempfile

SESSION_NUMBA_CACHE = tempfile.mkdtemp(prefix="lab-test-numba-")
os.environ["NUMBA_CACHE_DIR"] = SESSION_NUMBA_CACHE


def pytest_unconfigure(config) -> None:
    """Remove this session's numba cache."""
    shutil.rmtree(SESSION_NUMBA_CACHE, ignore_errors=True)
