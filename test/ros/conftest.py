"""Shared fixtures of the ROS-layer tests (all run without ROS unless marked otherwise)."""

import os
from pathlib import Path

# Message builders check every field here as rosidl would under rclpy (ismpc_ros.msgs).
os.environ.setdefault('ISMPC_MSG_CHECKS', 'strict')

from fake_planner import FakeConfig, FakePlanner
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def repo() -> Path:
    """The repository root."""
    return REPO


@pytest.fixture
def runtime():
    """A fresh standalone runtime (no recording), closed afterwards."""
    from ismpc_ros.runtime import Runtime
    rt = Runtime()
    yield rt
    rt.close()


@pytest.fixture
def fake_planner_classes():
    """(config class, planner class) standing in for ismpc_core.planner."""
    return FakeConfig, FakePlanner
