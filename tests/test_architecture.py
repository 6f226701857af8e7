"""Guards of the house: import layering, one env contract for every env id, one record."""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pidgym
from pidgym.envs.registration import ENV_IDS, SCHEDULE_ENV_IDS

PKG = Path(pidgym.__file__).parent

# ------------------------------------------------------------------ the house, as data
LAYERS: tuple[tuple[str, ...], ...] = (
    ("core",),
    ("optimizers", "metrics", "viz"),
    ("controllers",),
    ("sim",),
    ("analysis",),
    ("problems",),
    ("envs",),
    ("systems",),
    ("tuning", "rl"),
    ("commands", "entry"),
)
"""Rooms from the bottom up: a module imports only rooms of its own floor or below. ``core`` is
the package's top-level modules (errors, jit, options, registry, jsonio, provenance,
cli_common); ``systems`` the plant packages; ``entry`` ``pidgym/__init__.py``, ``cli.py`` and
``__main__.py``."""

FLOOR = {room: level for level, rooms in enumerate(LAYERS) for room in rooms}
GENERIC = tuple(room for room in FLOOR if room != "systems")
ENTRY_FILES = {"__init__.py", "cli.py", "__main__.py"}
THIRD_PARTY_FLOORS = {"gymnasium": FLOOR["problems"]}
"""Libraries only rooms from that floor up may import (the physics stays importable alone)."""


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _room(module: str) -> str:
    """The room of a module: ``core``, ``entry``, a package name, or ``systems``."""
    parts = module.split(".")
    if module == "pidgym" or (len(parts) == 2 and parts[1] in {"cli", "__main__"}):
        return "entry"
    if len(parts) == 2 and parts[1] not in FLOOR:
        return "core"
    return parts[1]


def _package(module: str) -> str:
    """The package privacy is judged by: a plant package, a top package, or core."""
    parts = module.split(".")
    if len(parts) > 2 and parts[1] == "systems":
        return ".".join(parts[:3])
    room = _room(module)
    return room if room not in ("entry",) else "core"


MODULES = {_module_name(p): p for p in sorted(PKG.rglob("*.py")) if "__pycache__" not in p.parts}


def _imports(path: Path) -> list[tuple[str, list[str], int]]:
    """Every import of a file, wherever it stands (module level, in a function, under
    ``TYPE_CHECKING``): ``(module, imported names, line)``; ``from pidgym import x`` of a
    submodule ``x`` is an import of ``pidgym.x``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    me = _module_name(path)
    out: list[tuple[str, list[str], int]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((a.name, [], node.lineno) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = me.split(".")[: -node.level or None]
                if path.name == "__init__.py":
                    base = me.split(".")[: len(me.split(".")) - node.level + 1]
                mod = ".".join([*base, *([node.module] if node.module else [])])
            else:
                mod = node.module or ""
            names = [a.name for a in node.names]
            subs = [n for n in names if f"{mod}.{n}" in MODULES]
            if subs:
                out.extend((f"{mod}.{n}", [], node.lineno) for n in subs)
            rest = [n for n in names if n not in subs]
            if rest or not subs:
                out.append((mod, rest, node.lineno))
    return out


def _own_imports() -> list[tuple[str, str, list[str], int]]:
    """pidgym's imports of its own modules; a bare ``import pidgym`` is what it does, the
    registration of the Gymnasium ids (:mod:`pidgym.envs.registration`)."""
    return [
        (me, "pidgym.envs.registration" if mod == "pidgym" else mod, names, line)
        for me, path in MODULES.items()
        for mod, names, line in _imports(path)
        if mod == "pidgym" or mod.startswith("pidgym.")
    ]


def test_every_room_has_a_floor():
    rooms = {_room(m) for m in MODULES}
    assert rooms <= set(FLOOR), f"rooms without a floor in LAYERS: {sorted(rooms - set(FLOOR))}"


def test_imports_never_point_up():
    bad = []
    for me, mod, _, line in _own_imports():
        if FLOOR[_room(mod)] > FLOOR[_room(me)]:
            bad.append(f"{MODULES[me].relative_to(PKG)}:{line} ({_room(me)}) imports {mod}")
    for me, path in MODULES.items():
        for mod, _, line in _imports(path):
            top = mod.split(".")[0]
            if top in THIRD_PARTY_FLOORS and FLOOR[_room(me)] < THIRD_PARTY_FLOORS[top]:
                bad.append(f"{path.relative_to(PKG)}:{line} imports {mod}")
    assert not bad, "\n".join(bad)


def test_no_generic_room_imports_a_plant():
    bad = [
        f"{MODULES[me].relative_to(PKG)}:{line} imports {mod}"
        for me, mod, _, line in _own_imports()
        if _room(me) in GENERIC and _room(mod) == "systems"
    ]
    assert not bad, "\n".join(bad)


def test_plants_never_import_each_other():
    bad = [
        f"{MODULES[me].relative_to(PKG)}:{line} imports {mod}"
        for me, mod, _, line in _own_imports()
        if _room(me) == _room(mod) == "systems" and _package(me) != _package(mod)
    ]
    assert not bad, "\n".join(bad)


def test_nothing_outside_commands_imports_commands():
    bad = [
        f"{MODULES[me].relative_to(PKG)}:{line} imports {mod}"
        for me, mod, _, line in _own_imports()
        if _room(mod) == "commands" and _room(me) not in ("commands", "entry")
    ]
    assert not bad, "\n".join(bad)


def test_no_private_name_crosses_a_package():
    """The interfaces between packages are public: no ``_name`` imported from another package
    (a plant package counts as one package; so does core)."""
    bad = []
    for me, mod, names, line in _own_imports():
        if _package(me) == _package(mod):
            continue
        leaf = mod.rsplit(".", 1)[-1]
        private = [n for n in names if n.startswith("_")]
        if leaf.startswith("_") and leaf not in ("__init__", "__main__", "_version"):
            private.append(leaf)
        if private:
            bad.append(f"{MODULES[me].relative_to(PKG)}:{line} takes {private} from {mod}")
    assert not bad, "\n".join(bad)


def test_no_import_cycle():
    """No cycle in the module graph, counting function-level and ``TYPE_CHECKING`` imports."""
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for me, mod, _, _ in _own_imports():
        target = mod
        while target not in MODULES and "." in target:
            target = target.rsplit(".", 1)[0]
        if target in MODULES and target != me and not me.startswith(target + "."):
            # importing a package runs its __init__; a package's own __init__ importing its
            # submodules is not a cycle of that submodule with its package
            if not target.startswith(me + ".") or MODULES[me].name != "__init__.py":
                graph[me].add(target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    import sys

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10_000))
    try:
        for v in graph:
            if v not in index:
                strong(v)
    finally:
        sys.setrecursionlimit(limit)
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


PLANT_WORDS = ("delta", "Delta", "DELTA", "exo", "Exo", "EXO", "pidgym.systems.")
"""Words that name a plant (or the plant packages) in code; generic rooms use none of them in
identifiers or strings (docstrings may mention them, as examples)."""

MATH_WORDS = {"optimizers": re.compile(r"\bdelta(0|_min|_max)?\b")}
"""Names that are mathematics, not a plant, per room: δ, the antenna step of BAS/IBAS (its
published parameter names ``delta0``, ``delta_min``, ``delta_max``) and the hypervolume
slab width."""


@pytest.mark.parametrize("room", GENERIC)
def test_generic_code_names_no_plant(room):
    bad = []
    for me, path in MODULES.items():
        if _room(me) != room:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docstrings = {
            id(n.body[0].value)
            for n in ast.walk(tree)
            if isinstance(n, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
            and n.body
            and isinstance(n.body[0], ast.Expr)
            and isinstance(n.body[0].value, ast.Constant)
        }
        # attribute docstrings: a string expression right after an assignment
        for n in ast.walk(tree):
            for field in ("body", "orelse"):
                seq = getattr(n, field, None)
                if isinstance(seq, list):
                    for a, b in zip(seq, seq[1:], strict=False):
                        if (
                            isinstance(a, ast.Assign | ast.AnnAssign)
                            and isinstance(b, ast.Expr)
                            and isinstance(b.value, ast.Constant)
                        ):
                            docstrings.add(id(b.value))
        for node in ast.walk(tree):
            text = None
            if isinstance(node, ast.Name):
                text = node.id
            elif isinstance(node, ast.Attribute):
                text = node.attr
            elif isinstance(node, ast.FunctionDef | ast.ClassDef | ast.AsyncFunctionDef):
                text = node.name
            elif isinstance(node, ast.arg):
                text = node.arg
            elif isinstance(node, ast.alias):
                text = node.name
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                if id(node) in docstrings:
                    continue
                text = node.value
            math_words = MATH_WORDS.get(room)
            if math_words is not None and text:
                text = math_words.sub("", text)
            if text and any(w in text for w in PLANT_WORDS):
                bad.append(f"{path.relative_to(PKG)}:{getattr(node, 'lineno', '?')}: {text[:60]!r}")
    assert not bad, "\n".join(bad)


# ---------------------------------------------------------------- env contract
def _checked(env_id: str, kwargs: dict) -> None:
    """Gymnasium's and SB3's env checkers on ``env_id``, asserting they warn of nothing."""
    import warnings

    from stable_baselines3.common.env_checker import check_env as sb3_check

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make(env_id, **kwargs).unwrapped, skip_render_check=True)
        sb3_check(gym.make(env_id, **kwargs).unwrapped, warn=True)
    assert not caught, [f"{w.category.__name__}: {w.message}" for w in caught]


def _env_kwargs(env_id: str, short_path_csv) -> dict:
    return {"waypoints": str(short_path_csv)} if "waypoints" in _options(env_id) else {}


@pytest.mark.parametrize("env_id", SCHEDULE_ENV_IDS)
def test_schedule_env_contract(env_id, short_path_csv):
    """The scheduling envs pass both checkers with no warning and are seeded."""
    kwargs = _env_kwargs(env_id, short_path_csv)
    _checked(env_id, kwargs)
    env = gym.make(env_id, **kwargs)
    a = np.linspace(-0.5, 0.5, env.action_space.shape[0]).astype(np.float32)
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=3)
        rewards, done = [], False
        while not done:
            obs, r, term, trunc, _ = env.step(a)
            rewards.append(r)
            done = term or trunc
        runs.append((obs, rewards))
    assert np.array_equal(runs[0][0], runs[1][0]) and runs[0][1] == runs[1][1]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_contract(env_id, short_path_csv):
    kwargs = _env_kwargs(env_id, short_path_csv)
    _checked(env_id, kwargs)
    env = gym.make(env_id, **kwargs)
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
