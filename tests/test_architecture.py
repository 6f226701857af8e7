"""Guards of the house: import layering, one env contract for every env id, one record."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pidgym
from pidgym.envs.registration import ENV_IDS

PKG = Path(pidgym.__file__).parent

UPPER = ("pidgym.envs", "pidgym.tuning", "pidgym.rl", "pidgym.commands")
PLANTS = ("pidgym.systems",)
FORBIDDEN = {
    "optimizers": UPPER
    + PLANTS
    + ("gymnasium", "pidgym.problems", "pidgym.sim", "pidgym.analysis", "pidgym.controllers"),
    "controllers": UPPER
    + PLANTS
    + ("gymnasium", "pidgym.problems", "pidgym.sim", "pidgym.analysis"),
    "sim": UPPER + PLANTS + ("gymnasium", "pidgym.problems", "pidgym.analysis"),
    "analysis": UPPER + PLANTS + ("gymnasium", "pidgym.problems"),
    "problems": UPPER + PLANTS,
    "systems": ("pidgym.tuning", "pidgym.rl", "pidgym.commands"),
    "envs": ("pidgym.tuning", "pidgym.rl", "pidgym.commands") + PLANTS,
    "tuning": ("pidgym.commands",) + PLANTS,
    "rl": ("pidgym.commands",) + PLANTS,
}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def _modules(package: str) -> list[Path]:
    return sorted((PKG / package).rglob("*.py"))


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_lower_layers_never_import_upper_ones(package):
    bad = []
    for path in _modules(package):
        for mod in _imports(path):
            for forbidden in FORBIDDEN[package]:
                if mod == forbidden or mod.startswith(forbidden + "."):
                    bad.append(f"{path.relative_to(PKG)} imports {mod}")
    assert not bad, "\n".join(bad)


def test_nothing_outside_commands_imports_commands():
    bad = []
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG)
        if rel.parts[0] in ("commands",) or rel.name in ("cli.py", "__main__.py"):
            continue
        for mod in _imports(path):
            if mod == "pidgym.commands" or mod.startswith("pidgym.commands."):
                bad.append(f"{rel} imports {mod}")
    assert not bad, "\n".join(bad)


PLANT_WORDS = ("delta", "exo", "Delta", "Exo")


@pytest.mark.parametrize("package", ["tuning", "rl"])
def test_generic_code_names_no_plant(package):
    """No plant name in the generic layers' code (identifiers and strings; docs excepted)."""
    bad = []
    files = _modules(package) + ([PKG / "envs" / "gain_env.py"] if package == "rl" else [])
    for path in files:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docstrings = {
            id(n.body[0].value)
            for n in ast.walk(tree)
            if isinstance(n, ast.Module | ast.ClassDef | ast.FunctionDef)
            and n.body
            and isinstance(n.body[0], ast.Expr)
            and isinstance(n.body[0].value, ast.Constant)
        }
        for node in ast.walk(tree):
            text = None
            if isinstance(node, ast.Name):
                text = node.id
            elif isinstance(node, ast.Attribute):
                text = node.attr
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                if id(node) in docstrings:
                    continue
                text = node.value
            if text and any(w in text for w in PLANT_WORDS):
                bad.append(f"{path.relative_to(PKG)}:{node.lineno}: {text[:60]!r}")
    assert not bad, "\n".join(bad)


# ---------------------------------------------------------------- env contract
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_contract(env_id, short_path_csv):
    kwargs = {"waypoints": str(short_path_csv)} if "waypoints" in _options(env_id) else {}
    env = gym.make(env_id, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    from stable_baselines3.common.env_checker import check_env as sb3_check

    sb3_check(gym.make(env_id, **kwargs).unwrapped, warn=True)
    # seeding: same seed -> same observation, info and reward
    a = np.linspace(-0.8, 0.8, env.action_space.shape[0]).astype(np.float32)
    o1, i1 = env.reset(seed=5)
    r1 = env.step(a)
    o2, i2 = env.reset(seed=5)
    r2 = env.step(a)
    assert np.array_equal(o1, o2) and i1 == i2 and r1[1] == r2[1]
    # vector == single
    n = 3
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    obs, _ = venv.reset(seed=11)
    acts = np.stack([a * (k - 1) / 2 for k in range(n)]).astype(np.float32)
    _, rew, term, trunc, info = venv.step(acts)
    assert term.all() and not trunc.any()
    for k in range(n):
        single = gym.make(env_id, **kwargs)
        o, _ = single.reset(seed=11 + k)
        assert np.array_equal(o, obs[k])
        _, r, _, _, inf = single.step(acts[k])
        assert r == rew[k]
        assert inf["cost"] == info["final_info"]["cost"][k]


def _options(env_id: str) -> list[str]:
    from pidgym.problems import problem_info

    name = gym.spec(env_id).kwargs["problem"]
    return problem_info(name).factory.OPTIONS.names


def test_typed_env_options_reject_strings():
    with pytest.raises(ValueError, match="randomize"):
        gym.make("ExoPID-v0", randomize="false")
    with pytest.raises(ValueError, match="unknown option"):
        gym.make("DeltaPID-v0", bogus=1)


# ---------------------------------------------------------------- one record
@pytest.mark.parametrize(
    "problem, options",
    [
        ("delta-monje", {"constraints": "deb"}),
        ("delta-tracking", {}),
        ("exo-fitness", {}),
        ("exo-fitness-both", {"shared_gains": True}),
    ],
)
def test_best_json_evaluate_equals_pidgym_evaluate(problem, options, tmp_path, short_path_csv):
    from pidgym.cli import main
    from pidgym.problems import problem_accepts
    from pidgym.tuning import RunSpec, run_tuning

    opts = dict(options)
    if problem_accepts(problem, "waypoints"):
        opts["waypoints"] = str(short_path_csv)
    spec = RunSpec(
        problem, "de", seed=1, budget=20, config={"pop_size": 10}, problem_options=opts, heldout=1
    )
    rec = run_tuning(spec, tmp_path / "run", progress=False)
    gains = ",".join(f"{k}={v!r}" for k, v in rec["best_gains"].items())
    seed = rec["evaluate"]["seed"]
    po = ",".join(f"{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in opts.items())
    args = [
        "evaluate",
        problem,
        "--gains",
        gains,
        "--seed",
        str(seed),
        "--json",
        str(tmp_path / "e.json"),
    ]
    if po:
        args += ["--problem-option", po]
    assert main(args) == 0
    ev = json.loads((tmp_path / "e.json").read_text())
    ev.pop("provenance", None)
    best = json.loads((tmp_path / "run" / "best.json").read_text())
    assert best["evaluate"] == ev


def test_problems_are_picklable():
    import pickle

    from pidgym.problems import available_problems, make_problem

    for name in available_problems():
        p = make_problem(name)
        q = pickle.loads(pickle.dumps(p))
        assert q.name == p.name and q.options == p.options and q.space == p.space


def test_kernel_stamp_covers_every_kernel_module():
    from pidgym import jit

    mods = jit.kernel_modules()
    assert "systems/exo/human_kernel.py" in mods  # inlined by systems/exo/simulate.py
    for path in PKG.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        if "@kernel" in text or "@parallel_kernel" in text:
            assert str(path.relative_to(PKG)) in mods
