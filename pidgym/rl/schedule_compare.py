"""Scheduled vs fixed gains at equal episode budgets on a multi-step scheduling env.

Every method acts through the scheduling env's ``Box(-1, 1)^dim`` action (the problem's
``SearchSpace`` mapping, docs/scheduling.md) and gets the same budget of **training
episodes** per run (``budget``). Methods:

``fixed``        one action for every segment; an optimiser over ``dim`` parameters;
``table``        one action per bin of the known scheduling variable (e.g. the carried
                 payload; bins :attr:`pidgym.envs.segmenter.Segmenter.table_edges`), an
                 optimiser over ``n_bins · dim`` parameters;
``segment``      one action per segment, an optimiser over ``K · dim`` parameters in the
                 full box;
``segment-rel``  the narrow parametrisation: half the budget tunes ``fixed`` gains ``a0``,
                 the other half tunes per-segment offsets ``a_k = clip(a0 + w · u_k, −1, 1)``,
                 ``u_k ∈ [−1, 1]^dim``, ``w`` = :attr:`ScheduleCompareConfig.rel_width` (in
                 action units: ``w = 0.1`` changes a log-scaled gain by a factor of at most
                 ``(hi/lo)^{w/2}``); ``table-rel`` the same with one offset per bin;
``ppo``, ``sac``, ``td3``  stable-baselines3 on the env's telescoping reward
                 (:mod:`pidgym.rl.vecenv`, :mod:`pidgym.rl.train`: ``gamma`` < 1), evaluated
                 with the deterministic policy.

Optimiser candidates are scored by their mean episode cost over ``per_candidate`` training
episodes drawn afresh each generation (common random numbers within a generation); a run
stops before a generation that would exceed the budget. Training episodes are
``reset(seed=s)`` with ``s`` drawn from the run's generator in ``[0, TRAIN_HIGH)`` (optimisers)
or the continuing sub-env streams of seeds ``seed + i`` (RL); the held-out episodes are
``reset(seed=HELDOUT_BASE + i)``, ``i < n_heldout``, above that range and the same for every
method and run. Results: :func:`run_schedule_comparison`; tables and figures:
:mod:`pidgym.rl.report_schedule`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.errors import ConfigError
from pidgym.jsonio import write_json
from pidgym.provenance import provenance

HELDOUT_BASE = 2**31 - 1000
"""Held-out episodes are ``reset(seed=HELDOUT_BASE + i)``."""
TRAIN_HIGH = 2**31 - 10**6
"""Optimisers' training episode seeds are drawn in ``[0, TRAIN_HIGH)``."""
OPT_METHODS = ("fixed", "table", "segment", "segment-rel", "table-rel")
RL_ALGOS = ("ppo", "sac", "td3")

Act = Callable[[np.ndarray, int, np.ndarray], np.ndarray]
"""``act(obs (n, d), segment k, scheduling variable (n,)) -> actions (n, dim)``."""


@dataclass
class ScheduleCompareConfig:
    """One scheduling comparison (module docstring).

    Attributes
    ----------
    env_id : str
        A scheduling env id (:data:`pidgym.envs.registration.SCHEDULE_ENV_IDS`).
    env_kwargs : dict
        Its options (e.g. ``{"pick_place": True}``).
    methods : tuple of str
        Optimised parametrisations (:data:`OPT_METHODS`).
    algos : tuple of str
        SB3 algorithms (:data:`RL_ALGOS`).
    seeds : int
        Seeds ``0 .. seeds-1`` per method.
    budget : int
        Training episodes per run.
    n_heldout : int
        Held-out episodes every run is scored on.
    per_candidate : int
        Training episodes per optimiser candidate.
    optimizer : str
        Registry name of the optimiser (default ``de``).
    rel_width : float
        ``w`` of the ``-rel`` parametrisations (action units, > 0).
    n_envs : int
        Batched episodes per RL env step.
    gamma : float or None
        RL discount (``None``: :func:`pidgym.rl.train.default_hyperparams`' 0.99).
    hyperparams : dict
        Per-algorithm SB3 overrides ``{"sac": {...}}``.
    """

    env_id: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    methods: tuple[str, ...] = ("fixed", "table", "segment", "segment-rel")
    algos: tuple[str, ...] = ("ppo", "sac", "td3")
    seeds: int = 5
    budget: int = 2500
    n_heldout: int = 20
    per_candidate: int = 5
    optimizer: str = "de"
    rel_width: float = 0.1
    n_envs: int = 16
    gamma: float | None = None
    hyperparams: dict[str, dict[str, Any]] = field(default_factory=dict)

    def validate(self) -> None:
        """Raise :class:`ConfigError` for bad values."""
        from pidgym.optimizers import available_optimizers
        from pidgym.rl.train import is_schedule_env

        if not is_schedule_env(self.env_id):
            from pidgym.envs.registration import SCHEDULE_ENV_IDS

            raise ConfigError(
                f"{self.env_id!r} is not a scheduling env; valid: {', '.join(SCHEDULE_ENV_IDS)} "
                "or an id registered with register_schedule_env"
            )
        bad = [m for m in self.methods if m not in OPT_METHODS]
        if bad:
            raise ConfigError(f"unknown method(s) {bad}; valid: {list(OPT_METHODS)}")
        bad = [a for a in self.algos if a not in RL_ALGOS]
        if bad:
            raise ConfigError(f"unknown RL algorithm(s) {bad}; valid: {list(RL_ALGOS)}")
        if self.optimizer not in available_optimizers():
            raise ConfigError(f"unknown optimizer {self.optimizer!r}")
        for name in ("seeds", "budget", "n_heldout", "per_candidate", "n_envs"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise ConfigError(f"{name} must be a positive integer, got {v!r}")
        if not float(self.rel_width) > 0:
            raise ConfigError(f"rel_width must be > 0, got {self.rel_width}")
        if not self.methods and not self.algos:
            raise ConfigError("nothing to compare: give at least one method or algorithm")


def make_venv(env_id: str, env_kwargs: Mapping[str, Any], n: int) -> Any:
    """The native scheduling vector env of ``env_id`` with ``n`` rows (unwrapped)."""
    import gymnasium as gym

    import pidgym  # noqa: F401  registers the envs

    v = gym.make_vec(env_id, num_envs=int(n), vectorization_mode="vector_entry_point",
                     **dict(env_kwargs))  # fmt: skip
    return v.unwrapped


def run_policy(venv: Any, seeds: list[int], act: Act) -> dict[str, np.ndarray]:
    """Run ``len(seeds)`` episodes (``venv.num_envs`` rows) with ``act``.

    Returns
    -------
    dict
        ``cost (n,)`` episode costs, ``gains (n, K, dim)`` physical gains per segment,
        ``schedvar (n, K)`` the scheduling variable of every segment.
    """
    obs, _ = venv.reset(seed=list(seeds))
    space = venv.problem.space
    gains, zs = [], []
    for k in range(venv.n_segments):
        z = venv.scheduling_variable()
        a = np.clip(np.asarray(act(obs, k, z), dtype=float), -1.0, 1.0)
        gains.append(space.from_action(a))
        zs.append(z)
        obs, _, term, _, info = venv.step(a.astype(np.float32))
    if not term.all():  # pragma: no cover - the env ends after its segments
        raise RuntimeError("episodes did not end after n_segments steps")
    return {
        "cost": np.asarray(info["final_info"]["episode_cost"], dtype=float),
        "gains": np.stack(gains, axis=1),
        "schedvar": np.stack(zs, axis=1),
    }


def bins(z: np.ndarray, edges: tuple[float, ...]) -> np.ndarray:
    """Bin index of the scheduling variable ``z (n,)``: bin ``j`` is ``(edges[j-1], edges[j]]``."""
    return np.searchsorted(np.asarray(edges, dtype=float), np.asarray(z, dtype=float), side="left")


def n_params(method: str, K: int, dim: int, n_bins: int) -> int:
    """Parameters of an optimised parametrisation."""
    base = method.removesuffix("-rel")
    return {"fixed": 1, "table": n_bins, "segment": K}[base] * dim


def policy_of(
    method: str, U: np.ndarray, dim: int, edges: tuple[float, ...],
    a0: np.ndarray | None = None, width: float = 0.1,
) -> Act:  # fmt: skip
    """The action function of parameter rows ``U (n, D)`` of a parametrisation (a row per
    episode); ``-rel`` methods add ``width · u`` to the fixed actions ``a0 (dim,)``."""
    U = np.atleast_2d(np.asarray(U, dtype=float))
    n = U.shape[0]
    base = method.removesuffix("-rel")

    def act(obs: np.ndarray, k: int, z: np.ndarray) -> np.ndarray:
        if base == "fixed":
            a = U[:, :dim]
        elif base == "table":
            a = U.reshape(n, -1, dim)[np.arange(n), bins(z, edges)]
        else:
            a = U.reshape(n, -1, dim)[:, k]
        if method.endswith("-rel"):
            a = np.clip(np.asarray(a0)[None, :] + width * a, -1.0, 1.0)
        return a

    return act


def _optimise(
    cfg: ScheduleCompareConfig, method: str, rng: np.random.Generator, budget: int,
    K: int, dim: int, edges: tuple[float, ...], a0: np.ndarray | None,
) -> tuple[np.ndarray, list[tuple[int, float]], int]:  # fmt: skip
    from pidgym.optimizers.registry import make_optimizer
    from pidgym.optimizers.space import SearchSpace

    D = n_params(method, K, dim, len(edges) + 1)
    pop = 10 if D <= dim else 20
    seed = int(rng.integers(0, 2**31))
    opt = make_optimizer(cfg.optimizer, SearchSpace(-np.ones(D), np.ones(D)), seed=seed,
                         pop_size=pop)  # fmt: skip
    per = int(cfg.per_candidate)
    venv, used, trace = None, 0, []
    while True:
        U = opt.ask()
        n = U.shape[0]
        if used + n * per > budget:
            break
        if venv is None or venv.num_envs != n * per:
            venv = make_venv(cfg.env_id, cfg.env_kwargs, n * per)
        seeds = rng.integers(0, TRAIN_HIGH, size=per).tolist()
        act = policy_of(method, np.repeat(U, per, axis=0), dim, edges, a0, cfg.rel_width)
        cost = run_policy(venv, seeds * n, act)["cost"]
        opt.tell(U, cost.reshape(n, per).mean(axis=1))
        used += n * per
        trace.append((used, float(opt.result.best_f)))
    if not trace:
        raise ConfigError(f"budget {budget} is below one generation ({pop} x {per} episodes)")
    return np.asarray(opt.result.best_x, dtype=float), trace, used


def train_optimised(cfg: ScheduleCompareConfig, method: str, seed: int, K: int, dim: int,
                    edges: tuple[float, ...]) -> dict[str, Any]:  # fmt: skip
    """Tune one parametrisation with ``cfg.budget`` training episodes; returns its
    parameters, fixed actions ``a0`` (``-rel``), trace and episodes used."""
    rng = np.random.default_rng([int(seed), OPT_METHODS.index(method)])
    a0, used0, trace0 = None, 0, []
    budget = int(cfg.budget)
    if method.endswith("-rel"):
        a0, trace0, used0 = _optimise(cfg, "fixed", rng, budget // 2, K, dim, edges, None)
    U, trace, used = _optimise(cfg, method, rng, budget - used0, K, dim, edges, a0)
    trace = trace0 + [(used0 + u, f) for u, f in trace]
    return {"params": U, "a0": a0, "trace": trace, "episodes": used0 + used}


def train_rl(cfg: ScheduleCompareConfig, algo: str, seed: int) -> tuple[Any, int, Any]:
    """Train one SB3 policy; returns ``(model, episodes used, venv adapter)``."""
    from pidgym.rl.train import TrainConfig, train

    tc = TrainConfig(env_id=cfg.env_id, algo=algo, timesteps=int(cfg.budget), seed=int(seed),
                     n_envs=int(cfg.n_envs), env_kwargs=dict(cfg.env_kwargs),
                     hyperparams=dict(cfg.hyperparams.get(algo, {})), gamma=cfg.gamma)  # fmt: skip
    res = train(tc)
    return res.model, res.episodes, res.venv


def run_method(cfg: ScheduleCompareConfig, method: str, seed: int) -> dict[str, Any]:
    """One (method, seed) run: train on ``cfg.budget`` episodes, score on the held-out ones."""
    t0 = time.perf_counter()
    held = make_venv(cfg.env_id, cfg.env_kwargs, 1)
    held.reset(seed=HELDOUT_BASE)
    K, dim = held.n_segments, held.problem.space.dim
    edges = tuple(held.segmenter.table_edges)
    rec: dict[str, Any] = {"method": method, "seed": int(seed)}
    if method in RL_ALGOS:
        model, episodes, _ = train_rl(cfg, method, seed)
        act = sb3_act(model)
        rec.update(episodes=int(episodes), params=None, a0=None, trace=[])
    else:
        if method.startswith("table") and not edges:
            raise ConfigError(f"{cfg.env_id}'s segmenter has no table_edges: no table method")
        tr = train_optimised(cfg, method, seed, K, dim, edges)
        rows = np.repeat(tr["params"][None], cfg.n_heldout, axis=0)
        act = policy_of(method, rows, dim, edges, tr["a0"], cfg.rel_width)
        rec.update(
            episodes=int(tr["episodes"]), params=tr["params"].tolist(), trace=tr["trace"],
            a0=None if tr["a0"] is None else tr["a0"].tolist(),
        )  # fmt: skip
    scores = heldout_scores(cfg.env_id, cfg.env_kwargs, act, cfg.n_heldout)
    scores.pop("heldout_seeds")
    rec.update(scores, seconds=round(time.perf_counter() - t0, 1))
    return rec


def sb3_act(model: Any) -> Act:
    """The action function of an SB3 model (deterministic policy)."""

    def act(obs: np.ndarray, k: int, z: np.ndarray) -> np.ndarray:
        return model.predict(obs, deterministic=True)[0]

    return act


def heldout_scores(env_id: str, env_kwargs: Mapping[str, Any], act: Act, n: int) -> dict[str, Any]:
    """Score ``act`` on the ``n`` held-out episodes ``reset(seed=HELDOUT_BASE + i)``; returns
    JSON-ready ``heldout_seeds``, ``heldout_costs``, ``heldout_mean``, ``heldout_gains``
    ``(n, K, dim)`` and ``heldout_schedvar`` ``(n, K)``."""
    venv = make_venv(env_id, env_kwargs, n)
    seeds = [HELDOUT_BASE + i for i in range(int(n))]
    out = run_policy(venv, seeds, act)
    return {
        "heldout_seeds": seeds,
        "heldout_costs": out["cost"].tolist(),
        "heldout_mean": float(out["cost"].mean()),
        "heldout_gains": out["gains"].tolist(),
        "heldout_schedvar": out["schedvar"].tolist(),
    }


def _same_setup(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    keys = ("env_id", "env_kwargs", "budget", "n_heldout", "per_candidate", "optimizer",
            "rel_width", "n_envs", "gamma", "hyperparams")  # fmt: skip
    return all(a.get(k) == b.get(k) for k in keys)


def run_schedule_comparison(
    cfg: ScheduleCompareConfig,
    out: str | Path | None = None,
    *,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run every (method, seed) of ``cfg``, seed by seed (module docstring).

    With ``out``, ``<out>/schedule_compare_<env>.json`` is rewritten after every run and a
    rerun with the same setup skips the runs it already holds (resumable); at the end the
    tables and figures of :func:`pidgym.rl.report_schedule.write_schedule_outputs` are written.
    """
    from pidgym.rl.report_schedule import file_stem, summarize, write_schedule_outputs

    cfg.validate()
    prov = provenance()  # the code this process runs (taken once, before any run)
    held = make_venv(cfg.env_id, cfg.env_kwargs, 1)
    held.reset(seed=HELDOUT_BASE)
    result: dict[str, Any] = {
        "kind": "schedule_compare",
        "env_id": cfg.env_id,
        "config": asdict(cfg),
        "gain_names": list(held.problem.space.names),
        "problem": {
            "name": held.problem.name,
            "cost_label": held.problem.cost_label,
            "cost_unit": held.problem.cost_unit,
            "divergence_penalty": float(held.problem.divergence_penalty),
        },
        "n_segments": int(held.n_segments),
        "table_edges": list(held.segmenter.table_edges),
        "boundary_times": None if held.boundary_times() is None
        else np.asarray(held.boundary_times()).tolist(),
        "heldout_seeds": [HELDOUT_BASE + i for i in range(cfg.n_heldout)],
        "runs": [],
    }  # fmt: skip
    path = Path(out) / f"{file_stem(cfg.env_id)}.json" if out is not None else None
    if path is not None and path.exists():
        old = json.loads(path.read_text(encoding="utf-8"))
        if _same_setup(old.get("config", {}), result["config"]):
            result["runs"] = old.get("runs", [])
            # the file's config lists every method and seed count it holds runs of
            oc = old["config"]
            for key in ("methods", "algos"):
                merged = list(dict.fromkeys([*oc.get(key, []), *result["config"][key]]))
                result["config"][key] = merged
            result["config"]["seeds"] = max(int(oc.get("seeds", 0)), int(cfg.seeds))
        elif old.get("runs"):
            raise ConfigError(
                f"{path} holds runs of a different setup (budget, held-out episodes, env "
                "options, ...); choose another output folder to keep them"
            )
    done = {(r["method"], r["seed"]) for r in result["runs"]}
    for seed in range(int(cfg.seeds)):
        for method in (*cfg.methods, *cfg.algos):
            if (method, seed) in done:
                continue
            rec = run_method(cfg, method, seed)
            rec["provenance"] = prov
            result["runs"].append(rec)
            log(f"{cfg.env_id} {method:11s} seed {seed}: held-out mean {rec['heldout_mean']:.4g} "
                f"({rec['episodes']} episodes, {rec['seconds']} s)")  # fmt: skip
            if path is not None:
                path.parent.mkdir(parents=True, exist_ok=True)
                write_json(path, result)
    result["summary"] = summarize(result)
    result["provenance"] = prov
    if out is not None:
        write_schedule_outputs(result, out)
    return result
