"""One tuning run: problem × optimiser × seed, with checkpoints, resume and result files.

``pidgym tune`` and every run of ``pidgym campaign`` call :func:`run_tuning` with a
:class:`RunSpec`, so a campaign run ``(p, o, s)`` is bit-identical to
``pidgym tune p --optimizer o --seed s`` with the same budget, iteration limit, configs and
held-out count.

Seed mapping
------------
The integer seed ``s`` of a run is the entropy of its root ``numpy.random.SeedSequence(s)``.
Its two spawned children are ``SeedSequence(s, spawn_key=(0,))``, which seeds the optimiser
(its PCG64 generator is the only source of the algorithm's random draws), and
``SeedSequence(s, spawn_key=(1,))``, whose first 32-bit word modulo ``2**31 - 1`` is the
run's fixed tuning noise seed (for problems with noise; every candidate of the run sees the
same noise). Nothing depends on the worker, the order of the runs, the problem or the
optimiser name: the same seed gives every optimiser the same noise realisation, so runs with
equal seeds form paired blocks for the rank statistics. Held-out draws come from one stream
shared by all runs (:mod:`pidgym.problems.heldout`).

Result folder
-------------
``config.json``
    The exact configuration (run spec, resolved optimiser config, problem description, seed
    mapping) and provenance.
``checkpoint.npz``
    The optimiser state every ``checkpoint_every`` iterations (resume after interruption).
``history.csv``
    Per completed iteration: ``iteration, evaluations, best_cost``.
``best.json``
    The run record: best gains, tuning cost, violation, evaluations, iterations, stop
    reasons, held-out scores and ``evaluate``: the same record ``pidgym evaluate`` writes for
    those gains; plus provenance. Written last: its presence marks a finished run.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pidgym.errors import ConfigError
from pidgym.jsonio import atomic_write_text, to_jsonable, write_json
from pidgym.problems import make_fitness, make_problem, record_and_heldout
from pidgym.problems.heldout import NOISE_SEED_HIGH
from pidgym.provenance import provenance

DEFAULT_HELDOUT = 20
"""Held-out draws per run (the issue asks for at least 20)."""


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one run (and nothing that does not).

    Attributes
    ----------
    problem : str
        Registered problem name.
    optimizer : str
        Registered optimiser name.
    seed : int
        Run seed (see the module docstring for the mapping), ``>= 0``.
    budget : int
        Maximum fitness evaluations.
    max_iterations : int or None
        Maximum completed iterations (iteration 1 = the initial population).
    config : mapping
        Optimiser config overrides (on top of the problem's ``optimizer_defaults``).
    problem_options : mapping
        Keyword options of the problem.
    heldout : int
        Held-out draws for re-scoring the best gains.
    checkpoint_every : int
        Iterations between checkpoints.
    """

    problem: str
    optimizer: str
    seed: int
    budget: int
    max_iterations: int | None = None
    config: Mapping[str, Any] = field(default_factory=dict)
    problem_options: Mapping[str, Any] = field(default_factory=dict)
    heldout: int = DEFAULT_HELDOUT
    checkpoint_every: int = 5

    def __post_init__(self) -> None:
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, int | np.integer)
            or self.seed < 0
        ):
            raise ConfigError(f"seed must be a non-negative int, got {self.seed!r}")
        if (
            isinstance(self.budget, bool)
            or not isinstance(self.budget, int | np.integer)
            or self.budget < 1
        ):
            raise ConfigError(f"budget must be a positive int (evaluations), got {self.budget!r}")
        if self.max_iterations is not None and (
            not isinstance(self.max_iterations, int | np.integer) or self.max_iterations < 1
        ):
            raise ConfigError(f"max_iterations must be a positive int, got {self.max_iterations!r}")
        if not isinstance(self.heldout, int | np.integer) or self.heldout < 0:
            raise ConfigError(f"heldout must be a non-negative int, got {self.heldout!r}")
        if not isinstance(self.checkpoint_every, int | np.integer) or self.checkpoint_every < 1:
            raise ConfigError(
                f"checkpoint_every must be a positive int, got {self.checkpoint_every!r}"
            )

    @property
    def scenario(self) -> str | None:
        """The campaign scenario of the run (the problem option ``scenario``), if any."""
        s = self.problem_options.get("scenario")
        return None if s is None else str(s)

    @property
    def run_id(self) -> str:
        """``problem[@scenario]/optimizer/s<seed>``: unique within a campaign."""
        p = self.problem if self.scenario is None else f"{self.problem}@{self.scenario}"
        return f"{p}/{self.optimizer}/s{int(self.seed)}"

    def relpath(self) -> Path:
        """Folder of the run inside a campaign's ``runs/`` directory (a loop spec file's
        problem folder is its stem plus a hash of its path, so two files never share one)."""
        name = self.problem
        if name.lower().endswith(".toml"):
            digest = hashlib.sha256(name.encode()).hexdigest()[:8]
            name = f"{Path(name).stem}-{digest}"
        p = name if self.scenario is None else f"{name}__{self.scenario}"
        return Path(p) / self.optimizer / f"seed{int(self.seed):04d}"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (the identity of the run)."""
        return {
            "problem": self.problem,
            "optimizer": self.optimizer,
            "seed": int(self.seed),
            "budget": int(self.budget),
            "max_iterations": None if self.max_iterations is None else int(self.max_iterations),
            "config": to_jsonable(dict(self.config)),
            "problem_options": to_jsonable(dict(self.problem_options)),
            "heldout": int(self.heldout),
            "checkpoint_every": int(self.checkpoint_every),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunSpec:
        return cls(**{k: d[k] for k in d})

    def digest(self) -> str:
        """Short hash of :meth:`to_dict` (a record belongs to exactly this spec)."""
        text = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def seed_sequences(seed: int) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    """``(optimizer, noise)`` children of ``SeedSequence(seed)`` (module docstring)."""
    opt_ss, noise_ss = np.random.SeedSequence(int(seed)).spawn(2)
    return opt_ss, noise_ss


def tuning_noise_seed(seed: int) -> int:
    """The run's fixed tuning noise seed (module docstring)."""
    _, noise_ss = seed_sequences(seed)
    return int(noise_ss.generate_state(1, dtype=np.uint32)[0]) % NOISE_SEED_HIGH


def _history_csv(history: np.ndarray) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["iteration", "evaluations", "best_cost"])
    for i, (ev, f) in enumerate(np.asarray(history).reshape(-1, 2), start=1):
        w.writerow([i, int(ev), repr(float(f))])
    return buf.getvalue()


def _identity(config: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in config.items() if k != "provenance"}


def build_config(spec: RunSpec) -> tuple[Any, dict[str, Any], dict[str, Any]]:
    """``(problem, optimizer_config_overrides, config_record)`` of a run spec."""
    from pidgym.optimizers import make_optimizer

    problem = make_problem(spec.problem, **dict(spec.problem_options))
    overrides = {**problem.optimizer_defaults, **dict(spec.config)}
    opt_ss, _ = seed_sequences(spec.seed)
    probe = make_optimizer(spec.optimizer, problem.space, seed=opt_ss, **overrides)
    noise = tuning_noise_seed(spec.seed)
    record = {
        "run_id": spec.run_id,
        "spec": spec.to_dict(),
        "spec_digest": spec.digest(),
        "optimizer": {"name": spec.optimizer, "config": to_jsonable(probe.config.to_dict())},
        "problem": to_jsonable(problem.describe()),
        "seeds": {
            "run_seed": int(spec.seed),
            "optimizer": {"entropy": opt_ss.entropy, "spawn_key": list(opt_ss.spawn_key)},
            "tuning_noise_seed": noise,
            "rule": "SeedSequence(seed).spawn(2): [0] optimiser, [1] tuning noise seed",
        },
    }
    return problem, overrides, record


def run_tuning(
    spec: RunSpec,
    out: str | os.PathLike[str],
    *,
    resume: bool = False,
    force: bool = False,
    progress: bool | None = None,
    lock: bool = True,
) -> dict[str, Any]:
    """Run (or resume) one tuning run and write its result folder (module docstring).

    Parameters
    ----------
    spec : RunSpec
    out : path
        Result folder (created).
    resume : bool
        Continue from ``checkpoint.npz`` if present; a finished run (``best.json`` of the same
        spec) is returned at once. The configuration must equal the saved one.
    force : bool
        Without ``resume``, overwrite a finished run (otherwise that is an error).
    progress : bool, optional
        tqdm bar over evaluations (default: only on a terminal).
    lock : bool
        Hold :class:`~pidgym.tuning.lock.FolderLock` on ``out`` while running (a campaign,
        which locks its whole folder, passes ``False`` for its runs).

    Returns
    -------
    dict
        The run record (also in ``best.json``), ``status = "ok"``.

    Raises
    ------
    FolderLockedError
        ``lock`` and another process is writing ``out``.
    """
    if not lock:
        return _run_tuning(spec, Path(out), resume=resume, force=force, progress=progress)
    from pidgym.tuning.lock import FolderLock

    with FolderLock(out, "tune"):
        return _run_tuning(spec, Path(out), resume=resume, force=force, progress=progress)


def _run_tuning(
    spec: RunSpec, out: Path, *, resume: bool, force: bool, progress: bool | None
) -> dict[str, Any]:
    from pidgym.optimizers import minimize

    problem, overrides, config = build_config(spec)
    cfg_path, best_path, ckpt = out / "config.json", out / "best.json", out / "checkpoint.npz"
    if cfg_path.exists():
        saved = json.loads(cfg_path.read_text(encoding="utf-8"))
        same = _identity(saved) == json.loads(json.dumps(to_jsonable(config)))
        if resume and not same:
            raise ConfigError(
                f"{out} holds a run with a different configuration ({saved.get('run_id')}, "
                f"digest {saved.get('spec_digest')}); use another --out or drop --resume"
            )
        if resume and best_path.exists():
            rec = json.loads(best_path.read_text(encoding="utf-8"))
            if rec.get("spec_digest") == spec.digest():
                rec.pop("provenance", None)
                return rec
        if not resume and best_path.exists() and not force:
            raise ConfigError(
                f"{out} already holds a finished run; use --resume, --force or another --out"
            )
    out.mkdir(parents=True, exist_ok=True)
    if not resume:
        for p in (best_path, ckpt):
            if p.exists():
                p.unlink()
    write_json(cfg_path, {**config, "provenance": provenance()})

    opt_ss, _ = seed_sequences(spec.seed)
    noise_seed = config["seeds"]["tuning_noise_seed"]
    fitness = make_fitness(problem, noise_seed)
    resumed = bool(resume and ckpt.exists())
    from pidgym.tuning.pareto import FrontTrace, write_run_front

    trace = FrontTrace.for_problem(problem, int(spec.budget))  # hypervolume curves (report)
    t0 = time.perf_counter()
    res = minimize(
        fitness,
        problem.space,
        spec.optimizer,
        int(spec.budget),
        max_iters=None if spec.max_iterations is None else int(spec.max_iterations),
        seed=opt_ss,
        config=overrides,
        progress=progress,
        checkpoint=ckpt,
        checkpoint_every=int(spec.checkpoint_every),
        constraint=problem.constraint,
        resume=resume,
        callbacks=() if trace is None else (trace,),
    )
    t_opt = time.perf_counter() - t0
    atomic_write_text(out / "history.csv", _history_csv(res.history))
    pareto = write_run_front(problem, res, out, trace)
    best_x, best_f = res.best_x, res.best_f
    if pareto is not None and best_x is None:  # a front: best.json describes its knee
        best_x, best_f = np.asarray(pareto["knee_x"]), float(pareto["knee_loss"][0])
    if best_x is None:
        raise RuntimeError(
            f"run {spec.run_id} found no point with a finite cost in {res.n_evals} evaluations"
        )
    t1 = time.perf_counter()
    evaluate, heldout = record_and_heldout(problem, best_x, int(spec.heldout), noise_seed)
    t_ho = time.perf_counter() - t1
    record: dict[str, Any] = {
        "run_id": spec.run_id,
        "status": "ok",
        "problem": spec.problem,
        "scenario": spec.scenario,
        "plant": problem.family,
        "optimizer": spec.optimizer,
        "seed": int(spec.seed),
        "spec": spec.to_dict(),
        "spec_digest": spec.digest(),
        "budget": int(spec.budget),
        "max_iterations": spec.max_iterations,
        "best_x": best_x.tolist(),
        "best_gains": dict(zip(problem.space.names, best_x.tolist(), strict=True)),
        "best_cost": float(best_f),
        "best_violation": (
            float(res.best_violation) if pareto is None else _front_violation(res, pareto)
        ),
        "feasible": bool(res.feasible),
        "n_evals": int(res.n_evals),
        "n_iters": int(res.n_iters),
        "stop_reasons": list(res.stop_reasons),
        "history": np.asarray(res.history).tolist(),
        "tuning_noise_seed": (
            problem.tuning_noise_seed(noise_seed) if problem.uses_noise else None
        ),
        "cost_label": problem.cost_label,
        "heldout_label": problem.heldout_label,
        "heldout": heldout,
        "evaluate": evaluate,
        "timing": {"optimize_s": t_opt, "heldout_s": t_ho, "resumed": resumed},
    }
    if pareto is not None:
        record["pareto"] = pareto
    record = to_jsonable(record)
    write_json(best_path, {**record, "provenance": provenance()})
    return record


def _front_violation(res: Any, pareto: Mapping[str, Any]) -> float:
    """Violation of a front's knee: 0 when the front is feasible, else the least violation."""
    return 0.0 if pareto["feasible"] else float(np.min(res.pareto_violation))


def deterministic_view(record: Mapping[str, Any]) -> dict[str, Any]:
    """The part of a run record that must be bit-identical between equal runs (no timings)."""
    return {k: v for k, v in record.items() if k not in ("timing", "provenance")}


def error_record(spec: RunSpec, exc: BaseException, tb: str = "") -> dict[str, Any]:
    """The record of a run that raised."""
    return {
        "run_id": spec.run_id,
        "status": "error",
        "problem": spec.problem,
        "scenario": spec.scenario,
        "optimizer": spec.optimizer,
        "seed": int(spec.seed),
        "spec": spec.to_dict(),
        "spec_digest": spec.digest(),
        "error": f"{type(exc).__name__}: {exc}",
        "traceback": tb,
    }


def finite(v: Any) -> bool:
    """Whether ``v`` is a finite number."""
    return isinstance(v, int | float) and math.isfinite(v)
