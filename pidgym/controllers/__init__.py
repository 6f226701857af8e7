"""Controllers, separate from the plants they drive.

* :mod:`pidgym.controllers.pid` — the filtered PID of eq. 22 (standard and parallel form, Tf of
  eq. 23, the ref. [2] pole-placement design) and its discrete realisation with anti-windup
  (gains in :mod:`~pidgym.controllers.pid_gains`, discretisation in
  :mod:`~pidgym.controllers.pid_discrete`, kernels in :mod:`~pidgym.controllers.pid_kernels`).
* :mod:`pidgym.systems.delta.computed_torque` — computed-torque control of the Delta robot (eq. 18)
  with the controller's own model parameters.
* :mod:`pidgym.systems.delta.monje` — Monje's frequency-domain specifications of ``C(s)/s²``
  (types in :mod:`~pidgym.systems.delta.monje_spec`, the numpy, compiled, python-control and
  sampled-data paths in ``frequency_numpy``, ``frequency_compiled``, ``frequency_reference``,
  ``frequency_sampled``).
* :mod:`pidgym.systems.exo.pid` — the exoskeleton's PID on the interaction torque.
* :mod:`pidgym.controllers.ziegler_nichols` — the closed-loop Ziegler-Nichols procedure.
* :mod:`pidgym.controllers.structures` — registry of controller structures (``pid``,
  ``pid2dof``, ``fopid``, ``adrc``, entry-point plug-ins) built on
  :mod:`~pidgym.controllers.structure_base`; :mod:`~pidgym.controllers.fopid` and
  :mod:`~pidgym.controllers.oustaloup` (fractional PID), :mod:`~pidgym.controllers.adrc`
  (linear ADRC), :mod:`~pidgym.systems.delta.monje_structures` (Monje specs for a FOPID).
"""
