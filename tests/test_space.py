"""SearchSpace: construction errors, unit/action round trips and repair (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pidgym.errors import ConfigError, ShapeError
from pidgym.optimizers import SearchSpace, repair_unit

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@st.composite
def spaces(draw: st.DrawFn) -> SearchSpace:
    dim = draw(st.integers(1, 6))
    lo, hi, logs = [], [], []
    for _ in range(dim):
        log = draw(st.booleans())
        if log:
            a = draw(st.floats(1e-6, 1e3))
            b = a * draw(st.floats(1.001, 1e6))
        else:
            a = draw(st.floats(-1e4, 1e4))
            b = a + draw(st.floats(1e-3, 1e4))
        lo.append(a)
        hi.append(b)
        logs.append(log)
    return SearchSpace(lo, hi, log=logs)


@st.composite
def space_and_unit(draw: st.DrawFn) -> tuple[SearchSpace, np.ndarray]:
    sp = draw(spaces())
    n = draw(st.integers(1, 5))
    u = draw(arrays(float, (n, sp.dim), elements=st.floats(0.0, 1.0)))
    return sp, u


@given(space_and_unit())
@settings(max_examples=200, deadline=None)
def test_from_unit_lands_inside_and_round_trips(case: tuple[SearchSpace, np.ndarray]) -> None:
    sp, u = case
    x = sp.from_unit(u)
    assert x.shape == u.shape
    assert np.all(sp.contains(x, tol=1e-12))
    np.testing.assert_allclose(sp.to_unit(x), u, atol=1e-9)


@given(space_and_unit())
@settings(max_examples=100, deadline=None)
def test_action_round_trip(case: tuple[SearchSpace, np.ndarray]) -> None:
    sp, u = case
    x = sp.from_unit(u)
    a = sp.to_action(x)
    assert np.all(a >= -1 - 1e-9) and np.all(a <= 1 + 1e-9)
    err = np.abs(sp.from_action(a) - x)
    assert np.all(err <= 1e-8 * (np.abs(x) + sp.width)), err


def test_endpoints_exact() -> None:
    sp = SearchSpace([0.01, -2.0], [100.0, 3.0], log=[True, False])
    np.testing.assert_array_equal(sp.from_unit([0.0, 0.0]), sp.lower)
    np.testing.assert_array_equal(sp.from_unit([1.0, 1.0]), sp.upper)
    # log dimension: the middle of the unit interval is the geometric mean
    assert sp.from_unit([0.5, 0.5])[0] == pytest.approx(1.0)


@given(arrays(float, (7, 3), elements=finite), st.sampled_from(["clip", "reflect"]))
@settings(max_examples=200, deadline=None)
def test_repair_unit_inside_and_idempotent(u: np.ndarray, mode: str) -> None:
    r = repair_unit(u, mode)
    assert np.all((r >= 0.0) & (r <= 1.0))
    np.testing.assert_array_equal(repair_unit(r, mode), r)
    inside = (u >= 0) & (u <= 1)
    np.testing.assert_array_equal(r[inside], u[inside])


@given(st.floats(-50, 50, allow_nan=False))
def test_reflect_is_a_triangle_wave(u: float) -> None:
    r = float(repair_unit(np.array([u]), "reflect")[0])
    expected = abs(((u + 1.0) % 2.0) - 1.0)
    assert r == pytest.approx(expected, abs=1e-12)
    # symmetric folding: reflecting u and -u gives the same point
    assert r == pytest.approx(float(repair_unit(np.array([-u]), "reflect")[0]), abs=1e-12)


def test_reflect_examples() -> None:
    np.testing.assert_allclose(
        repair_unit([-0.25, 1.25, 2.5, 0.5], "reflect"), [0.25, 0.75, 0.5, 0.5]
    )
    np.testing.assert_allclose(repair_unit([-0.25, 1.25, 0.5], "clip"), [0.0, 1.0, 0.5])


@given(spaces(), st.data())
@settings(max_examples=100, deadline=None)
def test_physical_repair_inside(sp: SearchSpace, data: st.DataObject) -> None:
    x = data.draw(arrays(float, (4, sp.dim), elements=st.floats(-1e5, 1e5)))
    for mode in ("clip", "reflect"):
        r = sp.repair(x, mode)
        assert np.all(sp.contains(r, tol=1e-9)), (mode, x, r)


def test_repair_of_nonpositive_log_values_goes_to_the_lower_bound() -> None:
    sp = SearchSpace([0.1, -1.0], [10.0, 1.0], log=[True, False])
    r = sp.repair([[-3.0, 2.0], [0.0, -1.5]], "reflect")
    np.testing.assert_allclose(r, [[0.1, 0.0], [0.1, -0.5]])
    np.testing.assert_allclose(sp.repair([[-3.0, 2.0]], "clip"), [[0.1, 1.0]])


def test_sample_uses_generator_and_stays_inside() -> None:
    sp = SearchSpace([0.1, -1], [10, 1], log=[True, False])
    a = sp.sample(np.random.default_rng(3), 100)
    b = sp.sample(np.random.default_rng(3), 100)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (100, 2) and np.all(sp.contains(a))


@pytest.mark.parametrize(
    ("lower", "upper", "kw", "exc"),
    [
        ([0, 0], [1], {}, ConfigError),
        ([1], [1], {}, ConfigError),
        ([0], [np.inf], {}, ConfigError),
        ([0], [1], {"log": True}, ConfigError),
        ([0, 0], [1, 1], {"names": ["a", "a"]}, ConfigError),
        ([[0]], [[1]], {}, ShapeError),
    ],
)
def test_bad_spaces_raise(lower, upper, kw, exc) -> None:
    with pytest.raises(exc):
        SearchSpace(lower, upper, **kw)


def test_config_round_trip_and_mapping() -> None:
    sp = SearchSpace([0.1, 0], [10, 5], names=["kp", "kd"], log=[True, False])
    assert SearchSpace.from_config(sp.to_config()) == sp
    assert sp.as_dict([1.0, 2.0]) == {"kp": 1.0, "kd": 2.0}
    np.testing.assert_array_equal(sp.from_mapping({"kd": 2.0, "kp": 1.0}), [1.0, 2.0])
    with pytest.raises(ConfigError, match="unknown"):
        sp.from_mapping({"kp": 1.0, "ki": 2.0, "kd": 0.0})


def test_check_rejects_bad_input() -> None:
    sp = SearchSpace([0, 0], [1, 1])
    with pytest.raises(ShapeError):
        sp.check(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="NaN"):
        sp.check([np.nan, 0.0])
    with pytest.raises(ValueError, match="outside"):
        sp.check([2.0, 0.0], inside=True)
    with pytest.raises(ConfigError, match="repair mode"):
        repair_unit([2.0], "wrap")
