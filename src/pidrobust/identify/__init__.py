"""Identification of a real arm from its logs: inertial parameters, armature, friction, payload.

`pidrobust.identify.regressor` builds the model ``tau = W(q, v, a) theta`` (Pinocchio's joint-torque
regressor with armature and friction columns) and its base parameters.
"""
