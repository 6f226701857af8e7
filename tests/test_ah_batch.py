"""The Åström–Hägglund test batches as data (pidgym.systems.loop.ah_batch).

Parameter values are typed from the publications (see docs/benchmark_batch.md for which were
checked against which source); the polynomials are checked against python-control's own
transfer-function arithmetic, built independently from the printed formulas.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from pidgym.errors import ConfigError, UnknownNameError
from pidgym.systems.loop import ah_batch

s = control.tf("s")


def _same_tf(num, den, g) -> None:
    """``num/den`` equals the python-control transfer function ``g`` (same frequency response)."""
    w = np.logspace(-3, 3, 61)
    ours = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
    np.testing.assert_allclose(ours, g(1j * w), rtol=1e-10)


def test_registry_names_and_amigo_batch_size():
    names = ah_batch.families()
    assert names[:9] == tuple(f"amigo_p{i}" for i in range(1, 10))
    # Åström & Hägglund (2004), test batch: member counts as listed per family
    counts = {n: len(ah_batch.family(n).members()) for n in names[:9]}
    assert counts == {
        "amigo_p1": 21, "amigo_p2": 21, "amigo_p3": 10, "amigo_p4": 6, "amigo_p5": 9,
        "amigo_p6": 9, "amigo_p7": 36, "amigo_p8": 11, "amigo_p9": 10,
    }  # fmt: skip
    assert len(ah_batch.amigo_batch()) == 133
    labels = [m.label for m in ah_batch.all_members()]
    assert len(labels) == len(set(labels))


def test_published_parameter_values():
    p1 = [m.params["T"] for m in ah_batch.family("amigo_p1").members()]
    assert p1[0] == 0.02 and p1[-1] == 1000 and 1.3 in p1 and len(p1) == 21
    p2 = [m.params["T"] for m in ah_batch.family("amigo_p2").members()]
    assert p2[0] == 0.01 and p2[-1] == 500
    assert [m.params["n"] for m in ah_batch.family("amigo_p4").members()] == [3, 4, 5, 6, 7, 8]
    p7 = ah_batch.family("amigo_p7").members()
    assert sorted({m.params["T"] for m in p7}) == [1, 2, 5, 10]
    # Benchmark systems (2000): RHP zero eq. (3) and oscillatory eq. (9)
    assert [m.params["alpha"] for m in ah_batch.family("bench_rhp_zero").members()] == [
        0.1, 0.2, 0.5, 1, 2, 5,
    ]  # fmt: skip
    assert [m.params["w0"] for m in ah_batch.family("bench_oscillatory").members()] == [
        1, 2, 5, 10,
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("name", "params", "build"),
    [
        ("amigo_p1", {"T": 0.5}, lambda: 1 / (1 + 0.5 * s)),
        ("amigo_p2", {"T": 2.0}, lambda: 1 / (1 + 2 * s) ** 2),
        ("amigo_p3", {"T": 0.2}, lambda: 1 / ((s + 1) * (1 + 0.2 * s) ** 2)),
        ("amigo_p4", {"n": 5}, lambda: 1 / (s + 1) ** 5),
        (
            "amigo_p5",
            {"alpha": 0.5},
            lambda: 1 / ((1 + s) * (1 + 0.5 * s) * (1 + 0.25 * s) * (1 + 0.125 * s)),
        ),  # fmt: skip
        ("amigo_p6", {"L1": 0.3}, lambda: 1 / (s * (1 + 0.7 * s))),
        ("amigo_p7", {"T": 5.0, "L1": 0.1}, lambda: 5 / ((1 + 5 * s) * (1 + 0.9 * s))),
        ("amigo_p8", {"alpha": 0.4}, lambda: (1 - 0.4 * s) / (s + 1) ** 3),
        ("amigo_p9", {"T": 0.3}, lambda: 1 / ((s + 1) * ((0.3 * s) ** 2 + 1.4 * 0.3 * s + 1))),
        ("bench_fast_slow", {}, lambda: 100 / (s + 10) ** 2 * (1 / (s + 1) + 0.5 / (s + 0.05))),
        ("bench_conditional", {}, lambda: (s + 6) ** 2 / (s * (s + 1) ** 2 * (s + 36))),
        ("bench_oscillatory", {"w0": 2.0}, lambda: 4 / ((s + 1) * (s**2 + 0.4 * s + 4))),
    ],
)
def test_members_match_printed_formula(name, params, build):
    m = ah_batch.family(name).member(**params)
    _same_tf(m.num, m.den, build())
    expected_delay = {"amigo_p1": 1.0, "amigo_p2": 1.0, "amigo_p6": 0.3, "amigo_p7": 0.1}
    assert m.delay == expected_delay.get(name, 0.0)


def test_every_member_is_strictly_proper_and_stable():
    for m in ah_batch.all_members():
        assert m.den.size > m.num.size, m.label
        assert m.delay >= 0
        poles = np.roots(m.den)
        finite = poles[np.abs(poles) > 1e-12]
        assert np.all(finite.real < 0), m.label
        g = m.tf()
        assert isinstance(g, control.TransferFunction)


def test_static_gains():
    for m in ah_batch.amigo_batch():
        if m.label.startswith("amigo_p6"):
            # integrating: velocity gain lim s G(s) = 1
            assert m.den[-1] == 0 and np.isclose(m.num[-1] / m.den[-2], 1.0)
        elif m.label.startswith("amigo_p7"):
            assert np.isclose(m.num[-1] / m.den[-1], m.params["T"])
        else:
            assert np.isclose(m.num[-1] / m.den[-1], 1.0), m.label
    fs = ah_batch.family("bench_fast_slow").members()[0]
    assert np.isclose(fs.num[-1] / fs.den[-1], 11.0)


def test_frequency_response_has_exact_delay():
    m = ah_batch.family("amigo_p1").member(T=2.0)
    w = np.array([0.1, 1.0, 3.0])
    expected = np.exp(-1j * w) / (1 + 2j * w)
    np.testing.assert_allclose(m.frequency_response(w), expected, rtol=1e-12)


def test_zero_time_constant_lowers_degree():
    m = ah_batch.family("amigo_p6").member(L1=1.0)  # T1 = 0: e^{-s}/s
    np.testing.assert_array_equal(m.den, [1.0, 0.0])


def test_bad_names_and_parameters():
    with pytest.raises(UnknownNameError, match="Did you mean 'amigo_p1'"):
        ah_batch.family("amigo_p1x")
    with pytest.raises(ConfigError, match="takes parameters"):
        ah_batch.family("amigo_p1").member(alpha=1.0)
    with pytest.raises(ConfigError, match="T must be finite and > 0"):
        ah_batch.family("amigo_p1").member(T=-1.0)
    with pytest.raises(ConfigError, match="L1 must be in"):
        ah_batch.family("amigo_p6").member(L1=1.5)
    with pytest.raises(ConfigError, match="positive integer"):
        ah_batch.family("amigo_p4").member(n=2.5)
