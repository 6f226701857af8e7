"""RL vs metaheuristics on the same envs, the same episode cost and the same episode budget.

Two settings (:data:`SETTINGS`):

``fixed``
    One scenario (the problem's tuning scenario). RL is a black-box optimiser of one gain set:
    each algorithm trains for ``budget`` episodes on the fixed env; its recommendation at
    ``c`` episodes is the deterministic policy's gains after the updates those ``c`` episodes
    paid for (label ``ppo``), and — the optimisers' convention — the best gains it has
    simulated so far (label ``ppo (best seen)``). Each optimiser minimises
    ``context_fitness(problem, default_context, noise_seed=seed)`` with ``budget`` evaluations;
    its recommendation at ``c`` evaluations is the best of its first ``c`` evaluated rows.
``randomized``
    Scenarios drawn per episode (the problem's ``RANDOMIZED_OPTIONS``, e.g. payload and plant
    masses, or test signal, posture, amplitude, timing, payload and interface stiffness). RL
    learns context -> gains from ``budget`` randomised episodes. Compared against (i) one
    optimiser-tuned gain set for all contexts (``psode (one set)``: tuned on the problem's
    nominal scenario with the same ``budget``) and (ii) an optimiser run per held-out context
    (``psode (per context)``: ``per_context_budget`` evaluations on each of the ``n_eval``
    contexts with a training noise seed, its x-axis counts the evaluations of all contexts
    together).

Scoring: every recommendation (at every checkpoint, every seed) is scored by the one
evaluator (:mod:`pidgym.rl.evaluate`) on the same held-out scenarios —
``ScenarioSet.heldout(problem, n_eval)``, the one held-out stream the campaigns use too —
whose contexts and noise seeds no run trained on. Scoring episodes are measurement, not part
of any method's budget; RL uses no evaluation rollouts of its own, so its budget is exactly
its training episodes.

Budget accounting: optimisers stop at exactly ``budget`` evaluations (a last batch is
truncated as :func:`pidgym.optimizers.minimize` does); RL budgets are rounded down to the
algorithm's granularity (:meth:`TrainConfig.episodes`); checkpoints are multiples of 64
episodes so that both are measured at the same x. IBAS's step schedule length ``max_iter``
is set to its iteration budget (``ceil(budget / 3)``, its own docstring's advice); all other
optimiser settings are the registry defaults. Optimiser runs of all seeds (and contexts)
advance in lockstep so that their proposals share batched simulation calls (one call
evaluates every pending proposal); this changes nothing in any run.

Outputs in ``out``: ``rl_compare_<env>_<setting>.json`` (everything), ``…_curves.csv``,
``…_curves.png`` (held-out mean cost vs episodes: median and IQR over seeds) and
``…_table.md`` (final costs per held-out scenario, evaluations to reach within 5 % of the
best optimiser's final cost).

This module runs one comparison (:func:`run_comparison`) and is the public face of the
modules it uses: :mod:`pidgym.rl.compare_config` (the configuration),
:mod:`pidgym.rl.compare_runs` (lockstep optimiser runs, RL runs with checkpoints) and
:mod:`pidgym.rl.compare_outputs` (summary, table, figure, files).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.problems import score
from pidgym.provenance import provenance
from pidgym.rl.compare_config import (
    CHECKPOINT_UNIT,
    SETTINGS,
    CompareConfig,
    checkpoints,
    env_problem,
    randomized_options,
)
from pidgym.rl.compare_outputs import (
    WITHIN,
    curve,
    file_stem,
    plot_curves,
    summarize,
    table_markdown,
    write_outputs,
)
from pidgym.rl.compare_runs import (
    OptimizerRun,
    _rl_run,
    optimizer_config,
    per_context_seeds,
    run_lockstep,
)
from pidgym.rl.evaluate import ScenarioSet, evaluate_gains

__all__ = [
    "CHECKPOINT_UNIT",
    "SETTINGS",
    "WITHIN",
    "CompareConfig",
    "OptimizerRun",
    "checkpoints",
    "curve",
    "env_problem",
    "file_stem",
    "optimizer_config",
    "per_context_seeds",
    "plot_curves",
    "randomized_options",
    "run_comparison",
    "run_lockstep",
    "summarize",
    "table_markdown",
    "write_outputs",
]


# ============================================================ the comparison
def run_comparison(
    cfg: CompareConfig,
    out: str | Path | None = None,
    *,
    progress: bool = False,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Run one comparison (module docstring); returns the result dict (also written to ``out``)."""
    cfg.validate()
    env_kwargs = cfg.full_env_kwargs()
    problem = env_problem(cfg.env_id, env_kwargs)
    scen = ScenarioSet.heldout(problem, cfg.n_eval)
    seeds = list(range(int(cfg.seeds)))
    ckpts = checkpoints(cfg.budget)
    # method label -> seed -> checkpoint -> gains (n_eval, dim)
    snaps: dict[str, dict[int, dict[int, np.ndarray]]] = {}
    meta: dict[str, dict[str, Any]] = {}
    t_start = time.perf_counter()

    # ---------------------------------------------------------------- RL
    for algo in cfg.algos:
        label = algo
        from pidgym.rl.train import default_hyperparams

        hp = default_hyperparams(algo, cfg.n_envs, int(cfg.budget))
        hp.update(cfg.hyperparams.get(algo, {}))
        meta[label] = {"kind": "rl", "algo": algo, "hyperparams": hp, "seconds": [], "episodes": []}
        if cfg.setting == "fixed":
            meta[f"{algo} (best seen)"] = {"kind": "rl-best-seen", "algo": algo}
        for s in seeds:
            t0 = time.perf_counter()
            r = _rl_run(cfg, algo, s, env_kwargs, scen, ckpts, progress)
            snaps.setdefault(label, {})[s] = r["policy"]
            if cfg.setting == "fixed":
                snaps.setdefault(f"{algo} (best seen)", {})[s] = r["best_seen"]
            meta[label]["seconds"].append(r["seconds"])
            meta[label]["episodes"].append(r["episodes"])
            log(f"  {algo} seed {s}: {r['episodes']} episodes in {time.perf_counter() - t0:.1f} s")

    # ---------------------------------------------------------------- optimisers
    runs: list[tuple[str, OptimizerRun, int | None]] = []
    one_label = "{} (one set)" if cfg.setting == "randomized" else "{}"
    for name in cfg.optimizers:
        for s in seeds:
            runs.append(
                (
                    one_label.format(name),
                    OptimizerRun(name, s, problem.default_context(), s, int(cfg.budget)),
                    None,
                )
            )
        if cfg.setting == "randomized":
            for s in seeds:
                for j, ctx in enumerate(scen.contexts):
                    opt_ss, noise = per_context_seeds(s, j)
                    runs.append(
                        (
                            f"{name} (per context)",
                            OptimizerRun(
                                name, opt_ss, ctx, noise, int(cfg.per_context_budget), block=s
                            ),
                            j,
                        )
                    )
    if runs:
        total = sum(r.budget for _, r, _ in runs)
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=total, unit="eval", desc="optimizers", leave=False)
        t0 = time.perf_counter()
        run_lockstep(problem, [r for _, r, _ in runs], bar.update if bar is not None else None)
        if bar is not None:
            bar.close()
        log(f"  optimizers: {total} evaluations in {time.perf_counter() - t0:.1f} s (lockstep)")
    # optimisers can be measured at any count: include the per-context budget itself
    pcb = int(cfg.per_context_budget)
    pc_ckpts = sorted(set(checkpoints(pcb, unit=min(CHECKPOINT_UNIT, pcb))) | {pcb})
    per_context: dict[tuple[str, int], dict[int, OptimizerRun]] = {}
    for label, r, j in runs:
        kind = "optimizer-per-context" if j is not None else "optimizer"
        meta.setdefault(
            label,
            {
                "kind": kind,
                "optimizer": r.name,
                "budget_per_run": r.budget,
                "config": optimizer_config(r.name, r.budget),
            },
        )
        if j is None:
            snaps.setdefault(label, {})[r.seed] = {
                c: np.repeat(r.best_of_first(c)[None], len(scen), axis=0)
                for c in ckpts
                if c <= r.n_evals
            }
            meta[label].setdefault("stop_reasons", []).append(list(r.opt.stop()))
        else:
            per_context.setdefault((label, int(r.block)), {})[j] = r
    for (label, s), by_ctx in per_context.items():
        snaps.setdefault(label, {})[s] = {
            len(by_ctx) * c: np.stack([by_ctx[j].best_of_first(c) for j in range(len(scen))])
            for c in pc_ckpts
        }

    # ---------------------------------------------------------------- scoring
    t0 = time.perf_counter()
    keys = [(m, s, c) for m in snaps for s in snaps[m] for c in sorted(snaps[m][s])]
    costs: dict[tuple[str, int, int], np.ndarray] = {}
    chunk = max(1, 200 // len(scen))
    for i in range(0, len(keys), chunk):
        part = keys[i : i + chunk]
        g = np.concatenate([snaps[m][s][c] for m, s, c in part], axis=0)
        tiled = ScenarioSet(
            scen.contexts * len(part),
            np.tile(scen.noise_seeds, len(part)),
            np.tile(scen.observations, (len(part), 1)),
        )
        cost = score(evaluate_gains(problem, g, tiled), problem).reshape(len(part), len(scen))
        for k, key in enumerate(part):
            costs[key] = cost[k]
    log(f"  scoring: {len(keys) * len(scen)} held-out episodes in {time.perf_counter() - t0:.1f} s")

    methods: dict[str, Any] = {}
    for m in snaps:
        runs_out = []
        for s in sorted(snaps[m]):
            cs = sorted(snaps[m][s])
            runs_out.append(
                {
                    "seed": s,
                    "episodes": cs,
                    "cost": [costs[(m, s, c)].tolist() for c in cs],
                    "mean_cost": [float(np.mean(costs[(m, s, c)])) for c in cs],
                    "final_gains": snaps[m][s][cs[-1]].tolist() if cs else None,
                }
            )
        methods[m] = {**meta.get(m, {}), "runs": runs_out}
    result = {
        "env_id": cfg.env_id,
        "setting": cfg.setting,
        "config": asdict(cfg),
        "env_kwargs": env_kwargs,
        "gain_names": list(problem.space.names),
        "problem": {
            "name": problem.name,
            "cost_label": problem.cost_label,
            "cost_unit": problem.cost_unit,
            "divergence_penalty": float(problem.divergence_penalty),
        },
        "heldout": {
            "seeds": list(range(len(scen))),
            "noise_seeds": scen.noise_seeds.tolist(),
            "observations": scen.observations.tolist(),
        },
        "methods": methods,
        "seconds": time.perf_counter() - t_start,
        "provenance": provenance(),
    }
    result["summary"] = summarize(result)
    if out is not None:
        write_outputs(result, Path(out))
    return result
