"""Visualization: the Meshcat view (:mod:`pidrobust.viz.meshcat`).

Nothing heavy is imported here: meshcat is imported when a view is created.
"""
