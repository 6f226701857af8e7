"""Shared fixtures: short Delta paths keep closed-loop tests fast."""

from __future__ import annotations

import numpy as np
import pytest

from pidgym.systems.delta.path import Waypoints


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


@pytest.fixture(scope="session")
def short_path_csv(tmp_path_factory) -> str:
    """The short path as a waypoint CSV file (for options given as JSON/CLI values)."""
    path = tmp_path_factory.mktemp("paths") / "short.csv"
    path.write_text(
        "t,x,y,z\n0.0,0.0,0.0,-0.508\n0.5,0.1,0.0,-0.60\n1.0,0.0,0.1,-0.55\n", encoding="utf-8"
    )
    return str(path)
