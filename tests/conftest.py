"""Shared test set-up: one torch thread per test worker (make test runs two workers on two cores)."""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_configure(config):
    try:
        import torch
    except ImportError:  # the package tests run without torch
        return
    torch.set_num_threads(1)
