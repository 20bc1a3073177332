"""pytest plugin (entry point ``pytest11: tpkern``): the ``arch`` fixture.

Tests that take ``arch`` run once per architecture in ``TPKERN_TEST_ARCHS`` (comma separated,
default ``cpu``); ``cuda`` is skipped where no CUDA device answers. Taichi is reset after each.
"""
from __future__ import annotations

import os

import pytest


def _archs() -> list[str]:
    return [a.strip() for a in os.environ.get("TPKERN_TEST_ARCHS", "cpu").split(",") if a.strip()]


def pytest_generate_tests(metafunc):
    if "arch" in metafunc.fixturenames:
        metafunc.parametrize("arch", _archs(), indirect=True)


@pytest.fixture
def arch(request):
    from tpkern import runtime

    name = request.param
    try:
        runtime.init(name)
    except Exception as exc:  # no such device here
        pytest.skip(f"arch {name} unavailable: {exc}")
    if name != "cpu" and runtime.current_arch() != name:
        pytest.skip(f"arch {name} unavailable")
    try:
        yield name
    finally:
        runtime.reset()  # the next test starts Taichi afresh (no fields or arch carried over)
