"""Human motions: analytic derivatives, endpoints, sampled trajectories, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from pidgym.errors import ShapeError, TrajectoryError
from pidgym.systems.exo.human import (
    MinimumJerkMotion,
    SampledMotion,
    SinusoidMotion,
    SmoothStepMotion,
    StepMotion,
)

T = np.linspace(0.0, 1.2, 241)


def _check_derivatives(m, t=T, rtol=1e-5, atol=1e-5):
    q, qd, qdd = m.evaluate(t)
    h = 1e-6
    qp, qdp, _ = m.evaluate(t + h)
    qm, qdm, _ = m.evaluate(np.maximum(t - h, 0.0))
    dt = (t + h) - np.maximum(t - h, 0.0)
    np.testing.assert_allclose(qd, (qp - qm) / dt[:, None], rtol=rtol, atol=atol)
    np.testing.assert_allclose(qdd, (qdp - qdm) / dt[:, None], rtol=rtol, atol=10 * atol)


def test_sinusoid_analytic():
    m = SinusoidMotion((0.3, 0.8), 0.5, 0.5, phase=0.3)
    q, qd, qdd = m.evaluate(T)
    w = np.pi
    np.testing.assert_allclose(q[:, 0], 0.3 + 0.5 * (np.sin(w * T + 0.3) - np.sin(0.3)), atol=1e-14)
    np.testing.assert_allclose(qd[:, 1], 0.5 * w * np.cos(w * T + 0.3), atol=1e-14)
    np.testing.assert_allclose(qdd[:, 1], -0.5 * w * w * np.sin(w * T + 0.3), atol=1e-13)


def test_minimum_jerk_chain():
    m = MinimumJerkMotion([[0.3, 0.8], [0.8, 1.2], [1.2, 0.6]], [0.3, 0.4], pauses=[0.1, 0.2])
    tab = m.segments()
    np.testing.assert_allclose(tab[:, 0], [0.1, 0.6])
    q, qd, _ = m.evaluate([0.0, 0.1, 0.25, 0.4, 0.5, 0.6, 1.0, 1.1])
    np.testing.assert_allclose(q[0], [0.3, 0.8])
    np.testing.assert_allclose(q[2], [0.55, 1.0], atol=1e-12)  # midpoint of the first move
    np.testing.assert_allclose(q[3:6], [[0.8, 1.2]] * 3, atol=1e-12)
    np.testing.assert_allclose(q[6:], [[1.2, 0.6]] * 2, atol=1e-12)
    assert qd[2, 0] == pytest.approx(1.875 * 0.5 / 0.3)
    edges = np.array([0.1, 0.4, 0.6, 1.0])
    _check_derivatives(m, T[np.abs(T[:, None] - edges).min(axis=1) > 1e-3])
    assert m.end_time == pytest.approx(1.0)


def test_smooth_step_is_one_min_jerk_move():
    m = SmoothStepMotion((0.3, 0.8), (0.5, -0.2), 0.3)
    q, qd, qdd = m.evaluate([0.0, 0.3, 2.0])
    np.testing.assert_allclose(q, [[0.3, 0.8], [0.8, 0.6], [0.8, 0.6]], atol=1e-12)
    np.testing.assert_allclose(qd, 0.0, atol=1e-12)
    np.testing.assert_allclose(m.step_target, [0.8, 0.6])


def test_step_holds_target():
    m = StepMotion((0.3, 0.8), 0.5)
    q, qd, _ = m.evaluate([0.0, 1.0])
    np.testing.assert_allclose(q, [[0.8, 1.3]] * 2)
    np.testing.assert_allclose(qd, 0.0)
    np.testing.assert_allclose(m.start, [0.3, 0.8])


def test_sampled_reproduces_smooth_function():
    ts = np.linspace(0, 1.0, 201)
    q = np.stack([0.3 + 0.2 * np.sin(4 * ts), 0.8 + 0.1 * ts**3], axis=1)
    m = SampledMotion(ts, q)
    t = np.linspace(0, 1.0, 97)
    qq, qd, _ = m.evaluate(t)
    np.testing.assert_allclose(qq[:, 0], 0.3 + 0.2 * np.sin(4 * t), atol=1e-7)
    np.testing.assert_allclose(qd[:, 0], 0.8 * np.cos(4 * t), atol=1e-4)
    _check_derivatives(m, np.linspace(0.001, 0.99, 50) + 1.3e-3, rtol=1e-4, atol=1e-4)
    q_end, qd_end, _ = m.evaluate([5.0])
    np.testing.assert_allclose(q_end[0], q[-1], atol=1e-12)
    np.testing.assert_allclose(qd_end[0], 0.0)


def test_sampled_from_csv(tmp_path):
    path = tmp_path / "m.csv"
    ts = np.linspace(0, 0.5, 11)
    np.savetxt(
        path, np.stack([ts, 0.3 + ts, 0.8 - ts], 1), delimiter=",", header="t,q1,q2", comments=""
    )
    m = SampledMotion.from_csv(str(path))
    np.testing.assert_allclose(m.evaluate([0.25])[0][0], [0.55, 0.55], atol=1e-12)
    bad = tmp_path / "bad.csv"
    bad.write_text("time,a,b\n0,1,2\n")
    with pytest.raises(TrajectoryError, match="header"):
        SampledMotion.from_csv(str(bad))


@pytest.mark.parametrize(
    "make",
    [
        lambda: SampledMotion([0, 0.1, 0.1, 0.3], np.zeros((4, 2))),
        lambda: SampledMotion([0.1, 0.2, 0.3, 0.4], np.zeros((4, 2))),
        lambda: SampledMotion([0, 0.1, 0.2, 0.3], np.full((4, 2), np.nan)),
        lambda: SinusoidMotion((0.3, 0.8), 0.5, -1.0),
        lambda: SmoothStepMotion((0.3, 0.8), 0.5, 0.0),
        lambda: StepMotion((np.nan, 0.8), 0.5),
    ],
)
def test_bad_motions_raise(make):
    with pytest.raises(TrajectoryError):
        make()


def test_bad_shapes_raise():
    with pytest.raises(ShapeError):
        StepMotion((0.1, 0.2, 0.3), 0.5)
    with pytest.raises(ShapeError):
        MinimumJerkMotion([[0.1, 0.2]], 0.3)
