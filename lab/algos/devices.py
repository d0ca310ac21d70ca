"""Where the networks run: ``"auto"``, ``"cpu"``, ``"cuda"`` or ``"cuda:N"``, checked against
this machine's torch."""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager

import torch

DEVICE_PATTERN = re.compile(r"auto|cpu|cuda(:\d+)?")
DEVICES = '"auto", "cpu", "cuda" or "cuda:N"'


def check_device_name(name: object) -> str:
    """``name`` if it spells a device this module resolves, else a ValueError listing them."""
    if not isinstance(name, str) or DEVICE_PATTERN.fullmatch(name) is None:
        raise ValueError(f"must be {DEVICES}, got {name!r}")
    return name


def resolve_device(name: str) -> torch.device:
    """The torch.device for ``name``: "auto" is CUDA device 0 when torch sees a GPU, else the
    CPU; "cuda"/"cuda:N" must exist (ValueError saying what this torch sees)."""
    check_device_name(name)
    if name == "cpu":
        return torch.device("cpu")
    available = torch.cuda.is_available()
    if name == "auto":
        return torch.device("cuda" if available else "cpu")
    if not available:
        build = f"torch {torch.__version__}, CUDA build {torch.version.cuda or 'none'}"
        raise ValueError(f'{name!r} requested, but torch sees no CUDA GPU ({build}); use "cpu"')
    device = torch.device(name)
    count = torch.cuda.device_count()
    if device.index is not None and device.index >= count:
        raise ValueError(f"{name!r} requested, but there are {count} CUDA devices (0..{count - 1})")
    return device


@contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """torch's intra-op threads set to ``threads`` for the block, restored after it.

    One thread is fastest for one seed's small networks (the lab's default, set when
    lab.algos is imported); a batched group of seeds does enough arithmetic per op that one
    thread per core trains it faster on an otherwise idle machine (experiments/README.md,
    "Many seeds in one learner"). Under load, threads that wait on each other make it slower.
    """
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)
