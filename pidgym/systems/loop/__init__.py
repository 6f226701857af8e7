"""User loops: LTI plants (transfer function, state space, dead time), nonlinear ODE plants,
and the Åström–Hägglund test batch, under a loop controller.

The loop specification, its batched evaluation and kernels, goals, the ``loop``, ``ah-*`` and
``foptd-rule`` problems and their figures.
"""
