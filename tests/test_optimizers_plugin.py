"""A third-party optimiser found through a real entry point (group ``pidgym.optimizers``).

The fixture copies ``tests/plugin_pkg`` to a temporary folder and ``pip install``s it into the
running environment (``--no-deps --no-build-isolation --no-index``: no network, a few
seconds), then the registry must find ``example-es`` by name and the plug-in must pass the same
conformance checks as the built-ins. The package is uninstalled afterwards unless it was
already installed. Skipped only if pip itself is unavailable.
"""

from __future__ import annotations

import importlib
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
import test_optimizers_conformance as conf

from pidgym.optimizers import available_optimizers, minimize, unregister_optimizer
from pidgym.optimizers.benchmark_functions import shifted_problem
from pidgym.optimizers.registry import ENTRY_POINT_GROUP, get_optimizer_class

PKG = Path(__file__).parent / "plugin_pkg"
DIST = "pidgym-plugin-example"
NAME = "example-es"


def _pip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pip", "--disable-pip-version-check", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def _installed() -> bool:
    try:
        metadata.distribution(DIST)
        return True
    except metadata.PackageNotFoundError:
        return False


@pytest.fixture(scope="module")
def plugin(tmp_path_factory: pytest.TempPathFactory):
    try:
        ok = _pip("--version").returncode == 0
    except (OSError, subprocess.SubprocessError):
        ok = False
    if not ok:
        pytest.skip("pip is not available in this environment")
    was_installed = _installed()
    src = tmp_path_factory.mktemp("plugin") / "plugin_pkg"
    shutil.copytree(PKG, src, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    proc = _pip("install", "--no-deps", "--no-build-isolation", "--no-index", "--quiet", str(src))
    assert proc.returncode == 0, f"pip install failed:\n{proc.stdout}\n{proc.stderr}"
    importlib.invalidate_caches()
    yield NAME
    unregister_optimizer(NAME)
    if not was_installed:
        _pip("uninstall", "--yes", "--quiet", DIST)
        sys.modules.pop("pidgym_plugin_example", None)


def test_entry_point_is_registered_by_name(plugin: str) -> None:
    eps = {ep.name: ep.value for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
    assert eps.get(plugin) == "pidgym_plugin_example:OnePlusOneES"
    assert plugin in available_optimizers(refresh=True)
    cls = get_optimizer_class(plugin)
    assert cls.__module__ == "pidgym_plugin_example" and cls.name == plugin


@pytest.mark.parametrize("check", conf.CHECKS_SIMPLE, ids=lambda c: c.__name__[6:])
def test_plugin_passes_the_conformance_checks(plugin: str, check) -> None:
    check(plugin)


def test_plugin_save_restore(plugin: str, tmp_path: Path) -> None:
    conf.check_save_restore(plugin, tmp_path)


def test_plugin_converges_on_shifted_sphere(plugin: str) -> None:
    errs, rand = [], []
    for s in range(5):
        p = shifted_problem("sphere", 3, s)
        errs.append(minimize(p, p.space, plugin, 3000, seed=s).best_f)
        rand.append(p(p.space.sample(np.random.default_rng(1000 + s), 3000)).min())
    assert np.median(rand) > 1e-2 >= np.median(errs)


# ------------------------------------------------------------------ a plug-in problem
def test_plugin_problem_is_found_and_tuned_like_a_built_in(plugin: str, tmp_path: Path) -> None:
    """``example-heater`` (entry-point group ``pidgym.problems``) works with every consumer."""
    import gymnasium as gym

    from pidgym.problems import available_problems, make_problem, record_at
    from pidgym.problems.registry import PROBLEMS
    from pidgym.tuning import RunSpec, run_tuning

    PROBLEMS.load_plugins(refresh=True)
    assert "example-heater" in available_problems()
    prob = make_problem("example-heater", tau=5.0)
    assert prob.name == "example-heater" and prob.family == "heater"
    with pytest.raises(ValueError, match="tau"):
        make_problem("example-heater", tau="5")  # typed options apply to plug-ins too
    rec = run_tuning(RunSpec("example-heater", "de", seed=0, budget=300), tmp_path / "r")
    # a PI on a first-order lag: more gain, less IAE; the tuned loop beats a weak controller
    weak = record_at(prob, np.array([0.01, 0.001]), 0)["cost"]
    assert rec["best_cost"] < 0.2 * weak and rec["evaluate"]["cost"] == rec["best_cost"]
    from pidgym.envs.gain_env import GainTuningEnv
    from pidgym.envs.registration import register_env

    register_env("ExampleHeaterPID-v0", "example-heater")  # any problem gets an env id
    env = gym.make("ExampleHeaterPID-v0").unwrapped
    assert isinstance(env, GainTuningEnv)
    obs, _ = env.reset(seed=0)
    _, reward, term, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert term and reward == -info["cost"]


# ------------------------------------------- a plug-in plant package and controller structure
_PLANT_SCRIPT = r"""
import json, sys
import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env
import pidgym
from pidgym.controllers.structures import available_structures, get_structure
from pidgym.envs.registration import ENV_IDS
from pidgym.problems import available_problems, make_problem, record_at
from pidgym.tuning import RunSpec, run_tuning

out = {"structures": list(available_structures()), "problems": available_problems(),
       "env_ids": list(ENV_IDS)}
env = gym.make("ExampleTankPID-v0")
check_env(env.unwrapped, skip_render_check=True)
obs, _ = env.reset(seed=0)
_, reward, term, _, info = env.step(np.zeros(3, dtype=np.float32))
out["env"] = {"reward": reward, "cost": info["cost"], "terminated": term}
rec = run_tuning(RunSpec("example-tank", "de", seed=0, budget=60, config={"pop_size": 12}),
                 sys.argv[1], progress=False)
out["tuned"] = {"best_cost": rec["best_cost"], "best_gains": rec["best_gains"],
                "evaluate": rec["evaluate"]}
prob = make_problem("example-tank")
out["weak"] = record_at(prob, np.array([0.01, 0.001, 1.0]), 0)["cost"]
# the same plant under a built-in structure, and the plug-in structure's C(jw)
pid = make_problem("example-tank", controller="fopid")
out["fopid_names"] = list(pid.space.names)
P = np.array([[2.0, 0.1, 5.0]])
w = np.logspace(-3, 1, 9)
lead = get_structure("example-leadpi")
out["c_jw"] = [[z.real, z.imag] for z in lead.frequency_response(P, w)[0]]
out["c_discrete"] = [[z.real, z.imag] for z in
                     get_structure("example-leadpi").discretize(P, 0.01).response(w)[0]]
print(json.dumps(out))
"""


def test_plugin_plant_and_structure_are_tuned_and_run_like_built_ins(plugin, tmp_path):
    """A plant package (``pidgym.systems`` entry point) and a controller structure
    (``pidgym.controllers`` entry point) from another distribution: their problem, env id and
    structure are found by name in a fresh interpreter, the env passes Gymnasium's checker,
    a tuning run improves on weak gains, and ``pidgym evaluate`` prints the tuned record."""
    import json

    proc = subprocess.run(
        [sys.executable, "-c", _PLANT_SCRIPT, str(tmp_path / "run")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "example-leadpi" in out["structures"] and "example-tank" in out["problems"]
    assert "ExampleTankPID-v0" in out["env_ids"]
    assert out["env"]["terminated"] and out["env"]["reward"] == -out["env"]["cost"]
    assert out["tuned"]["best_cost"] < 0.5 * out["weak"]
    assert out["tuned"]["evaluate"]["cost"] == out["tuned"]["best_cost"]
    assert out["fopid_names"] == ["kp", "ki", "lam", "kd", "mu"]
    # the plug-in structure's C(jw) is the formula (kp + ki/s)(Ts + 1)/(0.1 T s + 1), and its
    # Tustin realisation matches it well below the Nyquist frequency (pi/0.01 s = 314 rad/s)
    w = np.logspace(-3, 1, 9)
    s = 1j * w
    exact = (2.0 + 0.1 / s) * (5.0 * s + 1.0) / (0.5 * s + 1.0)
    c_jw = np.array([complex(*z) for z in out["c_jw"]])
    c_dt = np.array([complex(*z) for z in out["c_discrete"]])
    np.testing.assert_allclose(c_jw, exact, rtol=1e-12)
    np.testing.assert_allclose(c_dt, exact, rtol=2e-3)
    # pidgym evaluate on the plug-in plant gives the tuned run's record
    gains = ",".join(f"{k}={v!r}" for k, v in out["tuned"]["best_gains"].items())
    cli = subprocess.run(
        [
            sys.executable,
            "-m",
            "pidgym",
            "evaluate",
            "example-tank",
            "--gains",
            gains,
            "--json",
            str(tmp_path / "e.json"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert cli.returncode == 0, cli.stderr
    ev = json.loads((tmp_path / "e.json").read_text())
    ev.pop("provenance", None)
    assert ev == out["tuned"]["evaluate"]
