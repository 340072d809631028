"""Shared test fixtures."""

from __future__ import annotations

import pytest

from rptrack import _core


@pytest.fixture(autouse=True)
def _restore_threads():
    """A tracker sets the calling thread's kernel threads from its config (rust/par.rs): every test leaves
    the setting as it found it, so that one test's config does not run the next one's kernels."""
    before = _core.get_threads()
    yield
    _core.set_threads(before)
