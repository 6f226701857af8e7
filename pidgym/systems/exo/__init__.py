"""The 2-DOF upper-limb exoskeleton (Liu et al., IAENG IJAM 2024): PID on the interaction torque.

Parameters, arm and motor dynamics, human motions, the per-joint PID, the loop-at-a-time
linear model, the closed-loop kernels, presets and scenarios, the tuning problem, goals,
published numbers, figures and segments.
"""
