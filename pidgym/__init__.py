"""pidgym: reproducible, fast tuning of PID-type robot controllers.

Importing :mod:`pidgym` registers the Gymnasium environments ``DeltaPID-v0`` and ``ExoPID-v0``
(so ``gymnasium.make("DeltaPID-v0")`` works after ``import pidgym``, and
``gymnasium.make("pidgym:DeltaPID-v0")`` works in a fresh interpreter).

Batch convention (used everywhere): the batch/population axis leads. Joint arrays are
``(batch, n_joints)``, trajectories ``(batch, n_samples, n)``, populations ``(pop, dim)``.
Angles are radians, times seconds, torques N·m, unless a name says otherwise (``_deg``, ``_mm``).
"""

from pidgym._version import __version__

__all__ = ["__version__"]

try:  # registration needs gymnasium (a core dependency); keep the physics importable without it
    from pidgym.envs import registration as _registration

    _registration.register_envs()
except ImportError:  # pragma: no cover
    pass
