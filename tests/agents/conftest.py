"""Fixtures shared by the agents tests: :func:`tiny_models` (real SB3 models, built once)."""

from __future__ import annotations

import pytest
import tiny_models as _tiny


@pytest.fixture(scope="session")
def tiny_models(tmp_path_factory):
    """``{name: path}`` of :func:`tiny_models.build` (trained once per test session)."""
    return _tiny.build(tmp_path_factory.mktemp("tiny_models"))
