"""The Delta parallel robot (Pak, Kong & Ri, Robotica 2022): CTC + filtered PID.

Parameters, kinematics and dynamics, the waypoint path and its joint references, computed
torque, the Monje frequency specifications of the CTC-linearised joint, the closed-loop
kernels, scenarios, the tuning problem, goals, published numbers, figures and segments.
"""
