"""Studies over seeds, plants, plant parameters, models and tuning methods, on dask.distributed.

:func:`sweep` runs a study file (:mod:`hystcomp.studies.study`) task by task
(:mod:`hystcomp.studies.task`) on a ``LocalCluster``, an existing scheduler or serially,
resumably, into a tidy table and plots (:mod:`hystcomp.studies.runner`). Needs the optional extra ``[sweep]`` for dask.

``hystcomp.sweep`` at the package's top level is the function :func:`sweep`; this subpackage
stays importable by its full name (``from hystcomp.studies import load_study``).
"""

from .runner import SweepResult, sweep
from .study import Study, load_study
from .task import ROW_KEYS, run_task

__all__ = ["sweep", "SweepResult", "Study", "load_study", "run_task", "ROW_KEYS"]
