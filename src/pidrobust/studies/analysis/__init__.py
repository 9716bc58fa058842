"""Beyond the paper: tuning gamma, sampling limits, the attenuation check, robustness statistics.

One module per study, each with a function returning a frozen result object that has
``summary()`` (JSON-friendly), ``rows()`` (table), ``figure()`` (a matplotlib Figure) and
``write(out_dir)`` (CSV, JSON, PNG):

- `.gamma`: `gamma_sweep`; `.selection`: `select_gamma`.
- `.sampling`: `sampling_limit`, `sampling_curve`, `sampling_study`.
- `.attenuation`: `attenuation_study` (signals in `.signals`, the linearized
  worst case in `.linear`).
- `.montecarlo`: `monte_carlo`.

Figures are in `.figures`, shared helpers in `._common`.

Batches run on `pidrobust.batch.sweep`'s machinery (batched, optional ``concurrent.futures.Executor``,
failures recorded): the Monte Carlo study as scenario specs through `pidrobust.batch.sweep.run_sweep`,
the gamma sweep's Python-built scenarios through `.runner.run_scenarios`. The command line is
``pidrobust analyze gamma|sampling|attenuation|montecarlo``.
"""

from pidrobust.batch.runner import RunRecord, run_scenarios
from pidrobust.studies.analysis.attenuation import AttenuationStudy, attenuation_study
from pidrobust.studies.analysis.gamma import GammaSweep, gamma_sweep
from pidrobust.studies.analysis.montecarlo import Distributions, MonteCarloStudy, monte_carlo
from pidrobust.studies.analysis.sampling import (
    SamplingLimit,
    SamplingStudy,
    sampling_curve,
    sampling_limit,
    sampling_study,
)
from pidrobust.studies.analysis.selection import GammaSelection, select_gamma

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
