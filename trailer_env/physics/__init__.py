"""Physics of the tractor-semitrailer: parameters, presets, tyres, the corrected thesis linear
model, the nonlinear large-angle model, kinematics, roads, payload and jackknife detection.

Pure functions and frozen dataclasses only: nothing here imports gymnasium, matplotlib or the
agents.
"""
