"""proact.sim: the simulated co-assembly world, the control loop, episodes and metrics.

- `Scenario` / `load_scenario(path)` / `Scenario.preset(name)`: what an episode simulates.
- `run_episode(*, scenario, seed) -> EpisodeLog`: one episode (`proact.sim.build.build_episode`
  builds its parts, `proact.sim.episode.run` is the loop); `EpisodeLog.save/load`.
- `proact.sim.system`: `System.tick`, one control tick as a sequence of stages;
  `proact.sim.deciders`: what the robot shows (baseline, proactive, oracle, scripted);
  `proact.sim.recorder`: the log's table of fields.
- `proact.sim.metrics`: pure functions of logs (task, surface and block times, distances,
  contacts, filter activity, prediction accuracy and lead time, alerts).
"""

from proact.sim.episode import EpisodeLog, LogError, run_episode
from proact.sim.scenario import Scenario, load_scenario, preset_names, preset_path

__all__ = [
    "EpisodeLog",
    "LogError",
    "Scenario",
    "load_scenario",
    "preset_names",
    "preset_path",
    "run_episode",
]
