"""Algorithm-specific facts: the papers' defaults and equations, operators, registry, layering."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pidgym.optimizers as opts
from pidgym.errors import ConfigError
from pidgym.optimizers import (
    Optimizer,
    OptimizerConfig,
    SearchSpace,
    make_optimizer,
    minimize,
    register_optimizer,
)
from pidgym.optimizers.feasibility import better, better_or_equal, distinct_indices, ranks
from pidgym.optimizers.ibas import ibas_step, icmic
from pidgym.optimizers.registry import unregister_optimizer

SPACE3 = SearchSpace([-5.0] * 3, [5.0] * 3)


def shifted(X: np.ndarray) -> np.ndarray:
    return ((X - np.array([2.0, -2.5, 3.0])) ** 2).sum(axis=1)


# ------------------------------------------------------------------ defaults
def test_registry_defaults_follow_the_papers() -> None:
    pso = make_optimizer("pso", SPACE3).config
    assert (pso.pop_size, pso.chi, pso.c1, pso.c2, pso.repair) == (
        50,
        0.72984,
        2.05,
        2.05,
        "reflect",
    )
    de = make_optimizer("de", SPACE3).config
    assert (de.pop_size, de.F, de.CR, de.strategy, de.repair) == (50, 0.5, 0.9, "rand/1", "reflect")
    pd = make_optimizer("psode", SPACE3).config
    assert (pd.pop_size, pd.chi, pd.c1, pd.c2, pd.F, pd.CR) == (50, 0.72984, 2.05, 2.05, 0.5, 0.9)
    ga = make_optimizer("ga", SPACE3).config
    assert (ga.pop_size, ga.tournament_size, ga.p_crossover, ga.sigma, ga.n_elite) == (
        30,
        2,
        0.8,
        0.1,
        1,
    )
    assert ga.p_mutation is None and ga.mutation == "gaussian" and ga.repair == "reflect"
    bas = make_optimizer("bas", SPACE3).config
    assert (bas.c1, bas.c2, bas.c3, bas.d0, bas.delta0, bas.repair) == (
        0.95,
        0.01,
        0.95,
        0.5,
        0.5,
        "clip",
    )
    ib = make_optimizer("ibas", SPACE3).config
    assert (ib.a_x, ib.delta_max, ib.delta_min, ib.max_iter, ib.d0) == (0.7, 0.5, 0.005, 100, 0.5)


def test_constriction_factor_is_clerc_kennedy() -> None:
    phi = 2.05 + 2.05
    chi = 2.0 / abs(2.0 - phi - np.sqrt(phi * phi - 4.0 * phi))
    assert chi == pytest.approx(opts.PSOConfig().chi, abs=5e-6)


@pytest.mark.parametrize(
    "cls",
    [
        opts.PSOConfig,
        opts.DEConfig,
        opts.PSODEConfig,
        opts.GAConfig,
        opts.BASConfig,
        opts.IBASConfig,
    ],
)
def test_configs_are_frozen_and_validated(cls) -> None:
    cfg = cls()
    field = dataclasses.fields(cfg)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(cfg, field, 1)
    with pytest.raises(ConfigError):
        cls(max_resample=-1)
    with pytest.raises(ConfigError):
        cls(tol_x=float("nan"))


@pytest.mark.parametrize(
    ("name", "kw"),
    [
        ("pso", {"pop_size": 1}),
        ("pso", {"topology": "star"}),
        ("pso", {"chi": 0.0}),
        ("de", {"strategy": "rand/3"}),
        ("de", {"pop_size": 3}),
        ("de", {"CR": 1.5}),
        ("psode", {"sync": "yes"}),
        ("ga", {"n_elite": 30}),
        ("ga", {"crossover": "uniform"}),
        ("bas", {"direction": "negative"}),
        ("ibas", {"delta_min": 0.6}),
        ("ibas", {"max_iter": 2.5}),
    ],
)
def test_bad_config_values_raise(name, kw) -> None:
    with pytest.raises(ConfigError):
        make_optimizer(name, SPACE3, **kw)


# ------------------------------------------------------------------ Deb rules, indices
def test_deb_rules_truth_table() -> None:
    f = np.array([1.0, 5.0, 0.0, 2.0, np.inf])
    v = np.array([0.0, 0.0, 1.0, 0.5, 0.0])
    # feasible beats infeasible regardless of f; smaller violation wins among infeasible
    assert better(f[1], v[1], f[2], v[2]) and not better(f[2], v[2], f[1], v[1])
    assert better(f[3], v[3], f[2], v[2])
    assert better(f[0], v[0], f[1], v[1]) and not better(f[0], v[0], f[0], v[0])
    assert better_or_equal(f[0], v[0], f[0], v[0])
    assert not better(f[4], v[4], f[4], v[4])
    np.testing.assert_array_equal(ranks(f, v), [0, 1, 4, 3, 2])


@given(st.integers(4, 60), st.integers(1, 3), st.integers(0, 2**32 - 1))
@settings(max_examples=60, deadline=None)
def test_distinct_indices_are_distinct_and_exclude_the_target(n, k, seed) -> None:
    k = min(k, n - 1)
    rows = np.arange(n)
    r = distinct_indices(np.random.default_rng(seed), n, rows, k)
    assert r.shape == (n, k) and r.min() >= 0 and r.max() < n
    full = np.concatenate([rows[:, None], r], axis=1)
    assert all(len(set(row)) == k + 1 for row in full.tolist())


def test_distinct_indices_are_uniform() -> None:
    n, k = 6, 3
    rows = np.zeros(60_000, dtype=np.int64)
    r = distinct_indices(np.random.default_rng(0), n, rows, k)
    for j in range(k):  # every position uniform over {1..5}
        counts = np.bincount(r[:, j], minlength=n)
        assert counts[0] == 0
        np.testing.assert_allclose(counts[1:] / rows.size, 0.2, atol=0.01)


# ------------------------------------------------------------------ PSO
def test_pso_gbest_particle_stays_put_on_the_first_move() -> None:
    opt = make_optimizer("pso", SPACE3, seed=0)
    X0 = opt.ask()
    f0 = shifted(X0)
    opt.tell(X0, f0)
    X1 = opt.ask()
    g = int(np.argmin(f0))
    # v = 0 and p_i = x_i, so only the social term moves a particle; the best one has none
    np.testing.assert_array_equal(X1[g], X0[g])
    assert np.all(np.any(X1 != X0, axis=1)[np.arange(50) != g])


def test_pso_velocity_clamp_and_ring_topology() -> None:
    opt = make_optimizer("pso", SPACE3, seed=0, v_max=0.05, topology="ring")
    for _ in range(10):
        X = opt.ask()
        opt.tell(X, shifted(X))
        assert np.abs(opt.v).max() <= 0.05
    res = minimize(shifted, SPACE3, "pso", 3000, config={"topology": "ring"})
    assert res.best_f < 1e-3


# ------------------------------------------------------------------ DE
def test_de_binomial_crossover_with_cr_zero_changes_one_coordinate() -> None:
    opt = make_optimizer("de", SearchSpace([0.0] * 5, [1.0] * 5), seed=1, CR=0.0)
    X = opt.ask()
    opt.tell(X, X.sum(axis=1))
    T = opt.ask()
    n_diff = (T != opt.pop).sum(axis=1)
    assert np.all(n_diff == 1)


@pytest.mark.parametrize("strategy", ["rand/1", "best/1", "current-to-best/1", "rand/2", "best/2"])
def test_de_strategies_converge(strategy: str) -> None:
    res = minimize(shifted, SPACE3, "de", 3000, config={"strategy": strategy})
    assert res.best_f < 1e-2


# ------------------------------------------------------------------ PSO-DE
def test_psode_sync_batches_are_swarm_then_improved_bests() -> None:
    opt = make_optimizer("psode", SPACE3, seed=2)
    X = opt.ask()
    assert X.shape == (50, 3)
    opt.tell(X, shifted(X))
    sizes = []
    for _ in range(20):
        X = opt.ask()
        assert X.shape[0] == 50
        Pf_before = opt.Pf.copy()
        opt.tell(X, shifted(X))
        n_improved = int((opt.Pf < Pf_before).sum())
        assert n_improved == int(opt.changed.sum())
        if n_improved:
            T = opt.ask()
            assert T.shape[0] == n_improved  # a variable batch: only the improved bests
            sizes.append(n_improved)
            opt.tell(T, shifted(T))
    assert len(set(sizes)) > 3


def test_psode_async_is_one_particle_at_a_time() -> None:
    opt = make_optimizer("psode", SPACE3, seed=2, sync=False)
    X = opt.ask()
    opt.tell(X, shifted(X))
    evals0 = opt.n_evals
    while opt.n_iters < 2:
        X = opt.ask()
        assert X.shape == (1, 3)
        opt.tell(X, shifted(X))
    # one generation = 50 PSO moves + one DE trial per improved personal best
    assert 50 <= opt.n_evals - evals0 - 0 <= 100
    assert opt.particle == 0


def test_psode_orders_differ_but_both_converge() -> None:
    a = minimize(shifted, SPACE3, "psode", 2500, seed=4)
    b = minimize(shifted, SPACE3, "psode", 2500, seed=4, config={"sync": False})
    assert a.best_f != b.best_f
    assert a.best_f < 1e-3 and b.best_f < 1e-3


# ------------------------------------------------------------------ GA
@pytest.mark.parametrize(
    "kw", [{}, {"crossover": "blend"}, {"mutation": "polynomial"}, {"tournament_size": 3}]
)
def test_ga_elitism_and_variants(kw) -> None:
    opt = make_optimizer("ga", SPACE3, seed=3, **kw)
    X = opt.ask()
    opt.tell(X, shifted(X))
    best = opt.pf.min()
    for _ in range(40):
        X = opt.ask()
        assert X.shape == (29, 3)
        opt.tell(X, shifted(X))
        assert opt.pf.min() <= best  # the elite survives
        best = opt.pf.min()
    assert best < 0.05


# ------------------------------------------------------------------ BAS / IBAS
def test_bas_starts_at_the_centre_and_follows_eqs_34_to_37() -> None:
    sp = SearchSpace([0.0, 0.0], [10.0, 2.0])
    opt = make_optimizer("bas", sp, seed=0)
    X = opt.ask()
    assert X.shape == (3, 2)
    np.testing.assert_array_equal(X[0], sp.center)  # (38)
    u = sp.to_unit(X)
    np.testing.assert_allclose(u[1] + u[2], 2 * u[0])  # antennae x +- d b (34)
    b = (u[1] - u[0]) / 0.5
    assert np.linalg.norm(b) == pytest.approx(1.0)  # unit direction (35)
    opt.tell(X, np.array([0.0, 2.0, 1.0]))  # f(x_r) > f(x_l): step towards the left
    np.testing.assert_allclose(opt.x, u[0] - 0.5 * b)  # (36)
    assert opt.d == pytest.approx(0.95 * 0.5 + 0.01) and opt.delta == pytest.approx(0.95 * 0.5)
    d1, delta1 = opt.d, opt.delta
    X = opt.ask()
    u = sp.to_unit(X)
    b = opt._b  # the direction of this iteration (antennae may be clipped)
    np.testing.assert_allclose(u[1], np.clip(u[0] + d1 * b, 0, 1))
    opt.tell(X, np.array([0.0, 1.0, 2.0]))  # right better (ties too): step along +b
    np.testing.assert_allclose(opt.x, np.clip(u[0] + delta1 * b, 0, 1))


def test_bas_positive_direction_option() -> None:
    opt = make_optimizer("bas", SPACE3, seed=0, direction="positive")
    for _ in range(5):
        X = opt.ask()
        assert np.all(X[1] >= X[0]) and np.all(X[2] <= X[0])
        opt.tell(X, shifted(X))


def test_bas_raw_coordinates_step_in_physical_units() -> None:
    sp = SearchSpace([0.0, 0.0], [100.0, 1.0])
    opt = make_optimizer("bas", sp, seed=0, coordinates="raw", d0=0.2)
    X = opt.ask()
    assert np.linalg.norm(X[1] - X[0]) == pytest.approx(0.2)  # physical antenna length
    with pytest.raises(ConfigError, match="log"):
        make_optimizer("bas", SearchSpace([1.0], [10.0], log=True), coordinates="raw")


def test_ibas_step_schedule_is_eq_40() -> None:
    vals = [ibas_step(i, 0.5, 0.005, 100) for i in range(1, 101)]
    assert vals[0] == 0.5 and vals[-1] == pytest.approx(0.005)
    np.testing.assert_allclose(np.diff(vals), -(0.5 - 0.005) / 99)
    assert ibas_step(150, 0.5, 0.005, 100) == 0.005
    assert ibas_step(1, 0.5, 0.005, 1) == 0.5


def test_ibas_moves_by_the_scheduled_step_along_the_chaotic_direction() -> None:
    sp = SearchSpace([0.0] * 4, [1.0] * 4)
    opt = make_optimizer("ibas", sp, seed=1, max_iter=50)
    zs = []
    for i in range(1, 21):
        z_prev = opt.z.copy()
        X = opt.ask()
        np.testing.assert_allclose(opt.z, icmic(z_prev, 0.7))  # (39)
        b = opt.z / np.linalg.norm(opt.z)
        np.testing.assert_allclose(X[1], np.clip(X[0] + opt.d * b, 0, 1))
        opt.tell(X, ((X - 0.8) ** 2).sum(axis=1))
        step = np.linalg.norm(opt.x - X[0])
        if np.all((opt.x > 0) & (opt.x < 1)):
            assert step == pytest.approx(ibas_step(i, 0.5, 0.005, 50))
        zs.append(opt.z.copy())
    zs = np.array(zs)
    assert np.all(np.abs(zs) <= 1) and np.std(zs) > 0.3  # chaotic, not a fixed point


def test_icmic_guard_avoids_the_collapse_at_a_over_k() -> None:
    opt = make_optimizer("ibas", SearchSpace([0.0] * 3, [1.0] * 3), seed=0)
    z = opt._guard(np.array([0.7, 0.35, 1e-20]), 1e-3)  # 0.7/1, 0.7/2 map to sin(k pi) = 0
    assert np.all(np.abs(z) >= 1e-3) and not np.any(np.isclose(0.7 / z, np.round(0.7 / z)))


# ------------------------------------------------------------------ registry
def test_register_a_new_optimizer_without_touching_the_package() -> None:
    @dataclasses.dataclass(frozen=True)
    class RSConfig(OptimizerConfig):
        batch: int = 20

    @register_optimizer("test-random-search")
    class RandomSearch(Optimizer):
        config_cls = RSConfig
        state_keys = ()

        def _init_state(self) -> None:
            pass

        def _ask(self) -> np.ndarray:
            return self.rng.random((self.config.batch, self.dim))

        def _tell(self, U, f, v) -> bool:
            return True

    try:
        assert "test-random-search" in opts.available_optimizers()
        res = minimize(shifted, SPACE3, "test-random-search", 100, config={"batch": 7})
        assert res.n_evals == 100 and res.n_iters == 15 and res.optimizer == "test-random-search"
        with pytest.raises(ConfigError, match="already registered"):
            register_optimizer("test-random-search", opts.PSO)
        register_optimizer("test-random-search", RandomSearch)  # same class again: fine
    finally:
        unregister_optimizer("test-random-search")
    assert "test-random-search" not in opts.available_optimizers()
    with pytest.raises(TypeError):
        register_optimizer("not-an-optimizer", dict)


# ------------------------------------------------------------------ layering
def test_optimizers_layer_imports_no_robot_code() -> None:
    root = Path(opts.__file__).parent
    forbidden = ("pidgym.envs", "pidgym.systems", "pidgym.controllers", "pidgym.sim", "gymnasium")
    for path in root.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert not name.startswith(forbidden), f"{path.name} imports {name}"
