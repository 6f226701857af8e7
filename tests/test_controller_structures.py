"""Controller-structure registry: names, search spaces, PID wrapping, 2-DOF PID, plug-ins."""

from __future__ import annotations

import control
import numpy as np
import pytest

import pidgym.controllers.structures as structures
from pidgym.controllers.pid import PAPER_GAINS, discretize
from pidgym.controllers.structure_base import INPUTS, ControllerStructure
from pidgym.controllers.structures import available_structures, get_structure
from pidgym.errors import ConfigError, ShapeError, UnknownNameError
from pidgym.systems.delta.episode import delta_space

PAPER_STD = [1853.4, 1073.7, 0.0413]
KP, KI, KD = (float(np.ravel(a)[0]) for a in (PAPER_GAINS.kp, PAPER_GAINS.ki, PAPER_GAINS.kd))


def test_builtin_structures_and_parameter_layouts():
    assert {"pid", "pid2dof", "fopid", "adrc"} <= set(available_structures())
    assert get_structure("fopid").names == ("kp", "ki", "lam", "kd", "mu")
    assert get_structure("fopid", tf="free").names[-1] == "tf"
    assert get_structure("adrc").names == ("b0", "omega_c", "omega_o")
    assert get_structure("pid2dof").names == ("kp", "ki", "kd", "b", "c")
    sp = get_structure("fopid").search_space()
    assert sp.dim == 5 and list(sp.log) == [True, True, False, True, False]
    # the standard-form PID space is today's Delta tuning box
    assert get_structure("pid").search_space() == delta_space()
    assert get_structure("pid", tf="free").search_space() == delta_space("free")


def test_pid_structure_wraps_the_existing_discretisation():
    st = get_structure("pid", tf=0.0041)
    dc = st.discretize([PAPER_STD], 1e-3)
    coef = discretize(PAPER_GAINS, 1e-3).coef
    assert dc.ad[0, 0, 0] == coef[0] and dc.cd[0, 1] == coef[5] and dc.dd[0, 0] == coef[6]
    w = np.logspace(-1, 3, 50)
    ctf = control.tf([KD, KP, KI], [0.0041, 1.0, 0.0])
    np.testing.assert_allclose(
        st.frequency_response([PAPER_STD], w)[0], np.asarray(ctf(1j * w)).ravel(), rtol=1e-12
    )
    par = get_structure("pid", form="parallel", tf=0.0041)
    np.testing.assert_allclose(par.discretize([[KP, KI, KD]], 1e-3).ad, dc.ad, rtol=1e-15)


def test_pid2dof_weights_act_on_the_reference_only():
    w = np.logspace(0, np.log10(3000), 80)
    pid = get_structure("pid", form="parallel", tf=0.0041).discretize([[KP, KI, KD]], 1e-3)
    st = get_structure("pid2dof")
    one = st.discretize([[KP, KI, KD, 1.0, 1.0]], 1e-3)
    np.testing.assert_allclose(one.response(w, "r"), pid.response(w, "e"), rtol=1e-9)
    np.testing.assert_allclose(one.response(w, "y"), -pid.response(w, "e"), rtol=1e-9)
    # b = c = 0: the reference enters through the integral only, Ki/s/(Tf s + 1), Tustin
    zero = st.discretize([[KP, KI, KD, 0.0, 0.0]], 1e-3)
    cz = control.c2d(control.tf([KI], [0.0041, 1.0, 0.0]), 1e-3, "tustin")
    ref = np.asarray(cz(np.exp(1j * w * 1e-3))).ravel()
    np.testing.assert_allclose(zero.response(w, "r")[0], ref, rtol=1e-8)
    np.testing.assert_allclose(zero.response(w, "y"), one.response(w, "y"), rtol=1e-12)
    assert zero.integrator[0].tolist() == [0.0, 0.0, 1.0]
    assert not zero.bd[:, :, INPUTS.index("e")].any()


def test_unknown_names_bad_options_and_shapes_raise_clearly():
    with pytest.raises(UnknownNameError, match="fopid"):
        get_structure("fopdi")
    with pytest.raises(ConfigError, match="fopid"):
        get_structure("fopid", bogus=1)
    with pytest.raises(ShapeError, match=r"\(n, 5\)"):
        get_structure("fopid").discretize(np.ones((2, 3)), 1e-3)
    with pytest.raises(ConfigError, match="ts"):
        get_structure("adrc").discretize([[1.0, 50.0, 200.0]], 0.0)


class _Gain(ControllerStructure):
    """A pure proportional controller, as a third party would add one."""

    name = "p_only"

    @property
    def parameters(self):
        from pidgym.controllers.structure_base import Parameter

        return (Parameter("kp", "1/s^2", 1.0, 1e4, True),)

    def frequency_response(self, P, omega):
        P = self.check(P)
        return np.broadcast_to(P[:, :1], (P.shape[0], len(omega))).astype(complex)

    def discretize(self, P, ts):
        from pidgym.controllers.structure_base import DiscreteController

        P = self.check(P)
        n = P.shape[0]
        dd = np.zeros((n, 4))
        dd[:, 0] = P[:, 0]
        z = np.zeros((n, 0))
        return DiscreteController(
            np.zeros((n, 0, 0)), np.zeros((n, 0, 4)), z, z, dd, z, ts, "exact"
        )


def test_entry_point_structures_are_found(monkeypatch):
    import pidgym.registry as reg

    class EP:
        name = "p_only"
        value = "tests:_Gain"

        @staticmethod
        def load():
            return _Gain

    real = reg.metadata.entry_points
    monkeypatch.setattr(
        reg.metadata,
        "entry_points",
        lambda group=None: [EP] if group == structures.ENTRY_POINT_GROUP else real(group=group),
    )
    try:
        assert "p_only" in structures.STRUCTURES.names(refresh=True)
        assert "p_only" in available_structures()
        st = get_structure("p_only")
        assert isinstance(st, _Gain)
        assert st.discretize([[5.0]], 1e-3).response([1.0, 10.0]).tolist() == [[5.0, 5.0]]
    finally:
        structures.STRUCTURES.remove("p_only")


def test_the_usage_example_in_docs_controllers_runs():
    import re
    from pathlib import Path

    doc = Path(__file__).resolve().parent.parent / "docs" / "controllers.md"
    (block,) = re.findall(r"```python\n(.*?)```", doc.read_text(), re.S)
    ns: dict = {}
    exec(block, ns)
    assert not ns["run"].diverged.any() and ns["spec"].violations.shape == (1, 6)
