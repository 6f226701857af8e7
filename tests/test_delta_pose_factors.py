"""Delta model-set frequency goals: the loop-gain factors over the path's poses.

The factors are the eigenvalues of ``M(θ)⁻¹M̂(θ)``; checked against a direct eigenvalue
computation (numpy on the mass matrices), the first-pose special case, the dense path, and a
model whose plant is the controller's model (every factor 1)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pidgym.errors import ConfigError
from pidgym.problems import make_problem
from pidgym.systems.delta.goals import (
    POSE_SAMPLES,
    loop_gain_factors,
    pose_gain_factors,
    pose_indices,
)
from pidgym.systems.delta.path import cartesian_reference
from pidgym.systems.delta.robot import ik_k, mass_matrix_k, stack_params


def test_pose_indices():
    np.testing.assert_array_equal(pose_indices(18, 6), [0, 3, 7, 10, 14, 17])
    np.testing.assert_array_equal(pose_indices(4, 6), [0, 1, 2, 3])
    np.testing.assert_array_equal(pose_indices(18, 1), [0])
    with pytest.raises(ConfigError, match="pose samples"):
        pose_indices(18, 0)


@pytest.fixture(scope="module")
def models():
    p = make_problem("delta-monje", model_set="table-v", objectives="ms")
    return p, p.models()[0]


def test_factors_are_the_eigenvalues_at_each_pose(models):
    _, scs = models
    sc = scs[3]
    pts = np.asarray(sc.path.points, dtype=float)
    f = loop_gain_factors([sc])[0].reshape(-1, 3)
    idx = pose_indices(len(pts))
    assert f.shape == (len(idx), 3) and len(idx) == POSE_SAMPLES
    for row, i in zip(f, idx, strict=True):
        P = pts[i : i + 1]
        M = mass_matrix_k(ik_k(P, stack_params(sc.plant, 1)), stack_params(sc.plant, 1))[0]
        Mh = mass_matrix_k(ik_k(P, stack_params(sc.model, 1)), stack_params(sc.model, 1))[0]
        # generalised eigenproblem M̂ v = k M v, solved independently with numpy's eigvals
        ev = np.sort(np.linalg.eigvals(np.linalg.inv(M) @ Mh).real)
        np.testing.assert_allclose(row, ev, rtol=1e-10)
    np.testing.assert_allclose(loop_gain_factors([sc], 1)[0], f[0])  # the first pose
    same = replace(sc, plant=sc.model)
    np.testing.assert_allclose(loop_gain_factors([same]), 1.0, atol=1e-12)


def test_subsample_covers_the_dense_path(models):
    # measured: the first pose alone misses up to 11 % of the factors' range on table-v
    # (model 7: 0.654 vs 0.583); the 6-pose subsample is within 0.5 % of a 400-point path scan
    _, scs = models
    first_gap, sub_gap = [], []
    for sc in scs:
        wp = sc.path
        t = np.linspace(wp.t_start, wp.t_end, 400)
        d = pose_gain_factors(sc, cartesian_reference(wp, t)[0])
        s, f1 = loop_gain_factors([sc])[0], loop_gain_factors([sc], 1)[0]
        sub_gap.append(max(s.min() / d.min() - 1, 1 - s.max() / d.max()))
        first_gap.append(max(f1.min() / d.min() - 1, 1 - f1.max() / d.max()))
        assert s.min() >= d.min() - 1e-12 and s.max() <= d.max() + 1e-12
    assert max(sub_gap) < 0.006
    assert max(first_gap) > 0.10


def test_goal_worst_case_over_poses(models):
    p, scs = models
    X = p.space.sample(np.random.default_rng(3), 6)
    ms = p.goal_values(X, ["ms"], 0)["ms"]
    g = p.gains(X)
    from pidgym.systems.delta.goals import frequency_goal_values

    ks = np.unique(np.round(loop_gain_factors(scs), 12))
    ref = frequency_goal_values(g.kp, g.ti, g.td, g.tf, p.spec, ["ms"], ks)["ms"]
    np.testing.assert_allclose(ms.max(axis=1), ref.max(axis=1), rtol=1e-12)
    first = np.unique(np.round(loop_gain_factors(scs, 1), 12))
    ref1 = frequency_goal_values(g.kp, g.ti, g.td, g.tf, p.spec, ["ms"], first)["ms"]
    assert np.all(ms.max(axis=1) >= ref1.max(axis=1) - 1e-12)  # more poses: never better
