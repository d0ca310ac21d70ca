"""Compiled kernels follow their source: an edit to a callee in another file takes effect at
once, without deleting any cache (lab/sim/jit.py)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import lab
from lab.sim import jit, kernels

SIM_DIR = Path(jit.__file__).parent

# One reset: observe_batch (batch_kernels.py) calls _sense, which calls cast_beams (kernels.py).
OBSERVE = (
    "import json, lab\n"
    "from lab.sim import NavEnv\n"
    "obs, _ = NavEnv(world='empty').reset(seed=3)\n"
    "print(json.dumps({'lab': lab.__file__, 'obs': obs.tolist()}))\n"
)
# Halve the LiDAR range inside cast_beams: beams that saw a far wall now read less.
CALLEE = "    n = cos_a.shape[0]\n"
EDITED_CALLEE = CALLEE + "    rmax = 0.5 * rmax\n"


def _observe(root: Path) -> list[float]:
    """The first observation, computed by a fresh interpreter importing lab from ``root``,
    with numba's default (in-tree ``__pycache__``) cache, kept between calls."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(root)
    done = subprocess.run(
        [sys.executable, "-c", OBSERVE],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=240,
        check=True,
    )
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert Path(result["lab"]).resolve() == (root / "lab" / "__init__.py").resolve()
    return result["obs"]


def test_an_edited_callee_takes_effect_with_a_warm_cache(tmp_path: Path) -> None:
    (tmp_path / "lab").mkdir()
    shutil.copy(Path(lab.__file__), tmp_path / "lab" / "__init__.py")
    shutil.copytree(SIM_DIR, tmp_path / "lab" / "sim", ignore=shutil.ignore_patterns("__pycache__"))
    source = tmp_path / "lab" / "sim" / "kernels.py"
    original = source.read_text()
    assert original.count(CALLEE) == 1

    before = _observe(tmp_path)
    assert list((tmp_path / "lab" / "sim" / "__pycache__").glob("*.nbi")), "nothing was cached"

    source.write_text(original.replace(CALLEE, EDITED_CALLEE))
    after = _observe(tmp_path)
    assert after != before

    source.write_text(original)
    assert _observe(tmp_path) == before


def test_source_stamp_changes_with_any_file_of_the_package(tmp_path: Path) -> None:
    shutil.copytree(SIM_DIR, tmp_path / "sim", ignore=shutil.ignore_patterns("__pycache__"))
    stamp = jit.source_stamp(tmp_path / "sim")
    assert stamp == jit.SOURCE_STAMP
    with (tmp_path / "sim" / "movers.py").open("a") as f:
        f.write("\n")
    assert jit.source_stamp(tmp_path / "sim") != stamp


def test_the_suite_compiles_into_its_own_fresh_cache() -> None:
    session_cache = Path(os.environ["NUMBA_CACHE_DIR"]).resolve()  # tests/conftest.py
    assert session_cache.name.startswith("lab-test-numba-")
    cache = Path(kernels.cast_beams._cache.cache_path).resolve()
    assert cache.is_relative_to(session_cache)
