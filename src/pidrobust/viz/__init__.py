"""Visualization: the Meshcat view (`pidrobust.viz.meshcat`).

Nothing heavy is imported here: meshcat is imported when a view is created.
"""
