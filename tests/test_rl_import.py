"""The RL baseline stays optional: pidgym and its CLI import and build without torch/SB3."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytestmark = pytest.mark.rl


def test_pidgym_and_cli_import_without_torch_or_sb3():
    code = (
        "import sys\n"
        "sys.modules['torch'] = None\n"
        "sys.modules['stable_baselines3'] = None\n"
        "import pidgym, pidgym.cli\n"
        "parser = pidgym.cli.build_parser()\n"
        "args = parser.parse_args(['train-rl', 'DeltaPID-v0', '--out', 'x'])\n"
        "assert args.algo == 'ppo'\n"
        "args = parser.parse_args(['compare-rl', 'ExoPID-v0', '--out', 'x'])\n"
        "assert 'torch' not in [m for m, v in sys.modules.items() if v is not None]\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_train_rl_without_the_extra_fails_with_a_clear_message(tmp_path):
    code = (
        "import sys\n"
        "sys.modules['torch'] = None\n"
        "sys.modules['stable_baselines3'] = None\n"
        "from pidgym.cli import main\n"
        f"sys.exit(main(['train-rl', 'DeltaPID-v0', '--out', {str(tmp_path)!r}]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 2
    assert "pidgym[rl]" in out.stderr


def test_policies_evaluator_and_report_section_work_without_torch(tmp_path):
    code = (
        "import sys\n"
        "sys.modules['torch'] = None\n"
        "sys.modules['stable_baselines3'] = None\n"
        "from pidgym.rl.report import write_rl_report_section\n"
        "from pidgym.rl.evaluate import ScenarioSet, evaluate_policy\n"
        "from pidgym.rl.policies import FixedGainsPolicy\n"
        f"assert write_rl_report_section({str(tmp_path)!r}) == ''\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
