"""Keep PyBullet's C-level chatter (its build time on import, ``argv[0]=`` on every connect) off the console."""

from __future__ import annotations

import contextlib
import ctypes
import importlib
import os
import sys
from collections.abc import Iterator
from types import ModuleType


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Send file descriptor 1 to ``os.devnull`` for the duration (C code writes there, bypassing ``sys.stdout``).

    Does nothing when stdout has no file descriptor (some notebook kernels and captures).
    """
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), fd)
        yield
    finally:
        _flush_c_stdio()  # C stdio buffers a pipe: flush while it still points at devnull
        sys.stdout.flush()
        os.dup2(saved, fd)
        os.close(saved)


def quiet_import(name: str) -> ModuleType:
    """Import a module whose C part prints when loaded (pybullet prints its build time)."""
    with quiet_stdout():
        return importlib.import_module(name)


def _flush_c_stdio() -> None:
    # no C library handle on some platforms: then nothing buffered can be reached
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)
