"""Plant packages: one package per plant, holding everything that is that plant's.

Each package (:mod:`pidgym.systems.delta`, :mod:`pidgym.systems.exo`, :mod:`pidgym.systems.loop`)
holds the plant's parameters and dynamics, its references or tests, its closed-loop kernel,
scenarios, problem, goals, published numbers, figures and scheduling segments. Generic code
(controllers, analysis, the simulation engine, problems, envs, tuning, rl, commands) never
imports a plant package; plants reach it through the problem registry.
"""
