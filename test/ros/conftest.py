"""Fixtures of the node tests: one ROS session (own domain id, loopback DDS) per test session."""

from __future__ import annotations

from pathlib import Path
import sys
from typing import Iterator

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import harness  # noqa: E402

SCENARIO = Path(__file__).resolve().parent / 'scenario_surge.yaml'


@pytest.fixture(scope='session')
def ros_session(tmp_path_factory: pytest.TempPathFactory) -> Iterator[harness.Session]:
    with harness.running_session(tmp_path_factory.mktemp('ros')) as session:
        yield session


@pytest.fixture
def probe(ros_session: harness.Session) -> Iterator[harness.Probe]:
    with harness.Probe() as node:
        yield node


@pytest.fixture
def scenario_path() -> Path:
    return SCENARIO
