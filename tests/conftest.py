"""Shared fixtures: short Delta paths keep closed-loop tests fast."""

from __future__ import annotations

import numpy as np
import pytest

from pidgym.trajectories.delta_path import Waypoints


@pytest.fixture(scope="session")
def short_path() -> Waypoints:
    """A 1 s, three-waypoint pick-and-place path inside the Delta workspace."""
    return Waypoints.from_array(
        np.array(
            [
                [0.0, 0.0, 0.0, -0.508],
                [0.5, 0.1, 0.0, -0.60],
                [1.0, 0.0, 0.1, -0.55],
            ]
        )
    )
