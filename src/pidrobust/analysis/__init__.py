"""Beyond the paper: tuning gamma, sampling limits, the attenuation check, robustness statistics.

One module per study, each with a function returning a frozen result object that has
``summary()`` (JSON-friendly), ``rows()`` (table), ``figure()`` (a matplotlib Figure) and
``write(out_dir)`` (CSV, JSON, PNG):

- :mod:`.gamma`: :func:`gamma_sweep`; :mod:`.selection`: :func:`select_gamma`.
- :mod:`.sampling`: :func:`sampling_limit`, :func:`sampling_curve`, :func:`sampling_study`.
- :mod:`.attenuation`: :func:`attenuation_study` (signals in :mod:`.signals`, the linearized
  worst case in :mod:`.linear`).
- :mod:`.montecarlo`: :func:`monte_carlo`.

Figures are in :mod:`.figures`, shared helpers in :mod:`._common`.

Batches run on :mod:`pidrobust.sweep`'s machinery (batched, optional ``concurrent.futures.Executor``,
failures recorded): the Monte Carlo study as scenario specs through :func:`pidrobust.sweep.run_sweep`,
the gamma sweep's Python-built scenarios through :func:`.runner.run_scenarios`. The command line is
``pidrobust analyze gamma|sampling|attenuation|montecarlo``.
"""

from .attenuation import AttenuationStudy, attenuation_study
from .gamma import GammaSweep, gamma_sweep
from .montecarlo import Distributions, MonteCarloStudy, monte_carlo
from .runner import RunRecord, run_scenarios
from .sampling import SamplingLimit, SamplingStudy, sampling_curve, sampling_limit, sampling_study
from .selection import GammaSelection, select_gamma

__all__ = [
    "AttenuationStudy",
    "Distributions",
    "GammaSelection",
    "GammaSweep",
    "MonteCarloStudy",
    "RunRecord",
    "SamplingLimit",
    "SamplingStudy",
    "attenuation_study",
    "gamma_sweep",
    "monte_carlo",
    "run_scenarios",
    "sampling_curve",
    "sampling_limit",
    "sampling_study",
    "select_gamma",
]
