"""proact.experiments: the studies, each one command writing a results folder.

    proact study table1 [--quick] [--jobs N] [--local-cluster | --scheduler tcp://...]
    python -m proact.experiments.table1 [--quick] [--jobs N] [--dask ADDR] [--out DIR] ...

Every study is a `Study` (`proact.experiments.study`: design, jobs, analysis; one runner, one
command line), registered in `STUDY_NAMES`:

- `table1`: Table I, baseline vs proactive vs oracle, on 5 workers x 2 trials and on 50 workers;
- `robustness`: preferences, layouts, different workers (paper Fig. robust_collab);
- `safety`: conservative / leaning / touching / early-start workers, distance profiles
  (paper Figs. safe_collab and small_dist);
- `redteam`: adversarial people (lunge, swipes, long lean, walk-in) x sensor faults (dropouts,
  NaN/inf, jumps, ghosts, latency, bad first sightings) x none / SSA / robust SSA;
- `controllers`: none / stop-in-zone / ISO/TS 15066 SSM / SSA / robust SSA x baseline, proactive;
- `recorded`: real recorded arm motion replayed against the robot;
- `realism`: recorded vs simulated wrist motion, and the timing calibration;
- `intention`: plain / noise / PGD / IADA training and goal inference.

Episodes run through `proact.experiments.runner` (a local process pool by default, Dask on
request); results are identical whichever engine runs them.
"""

from __future__ import annotations

from proact.experiments.common import StudyOptions
from proact.experiments.runner import Engine, EpisodeRecord, EpisodeResult, Job, run_jobs
from proact.experiments.study import STUDY_NAMES, Sizes, Study, get_study, run, run_study

__all__ = [
    "STUDY_NAMES",
    "Engine",
    "EpisodeRecord",
    "EpisodeResult",
    "Job",
    "Sizes",
    "Study",
    "StudyOptions",
    "get_study",
    "run",
    "run_jobs",
    "run_study",
    "study_names",
]


def study_names() -> list[str]:
    """The registered studies, in `STUDY_NAMES` order."""
    return list(STUDY_NAMES)
