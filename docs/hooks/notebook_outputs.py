"""mkdocs hook: executed notebooks show their static outputs on the site.

mkdocs-jupyter executes each notebook with ``store_widget_state`` on, and nbconvert then renders
an ipywidgets output as a widget view that needs the live widget JavaScript from a CDN (a blank
box offline). Without the stored state nbconvert takes the output's next representation: the
tuner's static HTML (its figure as a PNG, the metrics table and the recorded Meshcat view).
"""

from __future__ import annotations

import mkdocs_jupyter.nbconvert2 as _nbconvert2

_original = _nbconvert2.get_nbconvert_app


def _without_widget_state(*args, **kwargs):
    app = _original(*args, **kwargs)
    app.config["ExecutePreprocessor"]["store_widget_state"] = False  # app.config.update put a dict there
    return app


def on_startup(command, dirty):
    _nbconvert2.get_nbconvert_app = _without_widget_state
