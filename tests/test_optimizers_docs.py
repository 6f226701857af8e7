"""The code in docs/optimizers.md runs (three-line usage, ask/tell loop, plug-in example)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from pidgym.optimizers import available_optimizers, minimize, unregister_optimizer

DOC = Path(__file__).resolve().parent.parent / "docs" / "optimizers.md"


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)


def test_three_lines_and_ask_tell_loop_run() -> None:
    blocks = _blocks()
    ns: dict = {}
    exec(blocks[0], ns)  # noqa: S102 - our own documentation
    assert ns["res"].n_evals == 2500 and ns["res"].best_f < 1e-3
    ns["fitness"] = lambda X: ((X - np.array([3.0, 1.0, 0.5])) ** 2).sum(axis=1)
    loop = blocks[1].replace("from pidgym.optimizers import", "#")
    exec("from pidgym.optimizers import make_optimizer\n" + loop, ns)  # noqa: S102
    assert ns["opt"].n_evals >= 5000 or ns["opt"].stop()


def test_plugin_example_registers_and_runs() -> None:
    block = next(b for b in _blocks() if "class OnePlusOneES" in b)
    block = block.replace('"example-es"', '"doc-example-es"')
    ns: dict = {}
    try:
        exec(block, ns)  # noqa: S102
        assert "doc-example-es" in available_optimizers()
        from pidgym.optimizers import SearchSpace

        space = SearchSpace([-5.0] * 3, [5.0] * 3)
        res = minimize(lambda X: ((X - 2.0) ** 2).sum(axis=1), space, "doc-example-es", 1500)
        assert res.best_f < 1e-6
    finally:
        unregister_optimizer("doc-example-es")


def test_doc_mentions_every_builtin() -> None:
    text = DOC.read_text(encoding="utf-8")
    for name in ("pso", "de", "psode", "ga", "bas", "ibas"):
        assert f"| `{name}` |" in text
    assert "0.72984" in text and "pidgym-optimizer-state" in text
