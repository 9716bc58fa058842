"""The paper's study: its constants, closed-form dynamics, cases and the reproduction.

``pidrobust.paper`` is this package: ``paper.KP``, ``paper.trajectory()``, ``paper.run_case(...)``.
"""

from pidrobust.studies.paper.cases import *  # noqa: F403
from pidrobust.studies.paper.cases import __all__ as _cases_all
from pidrobust.studies.paper.constants import *  # noqa: F403
from pidrobust.studies.paper.constants import __all__ as _constants_all

__all__ = [*_cases_all, *_constants_all]
