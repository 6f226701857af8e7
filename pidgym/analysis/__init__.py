"""Frequency-domain analysis of ``L(jω) = P(jω)·C(jω)``: margins, Ms, Mt, peaks, stability.

Generic over plants: LTI models with dead time (:mod:`pidgym.analysis.lti`), continuous and
sampled-data loops. Plants plug in their frequency response; nothing here names a plant.
"""
