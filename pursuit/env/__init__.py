"""Learning environments (optional ``rl`` extra: ``pip install setmem-pursuit[rl]``).

* :class:`PursuitParallelEnv`: a PettingZoo ``ParallelEnv``, the pursuers as
  agents against one of the library's evaders;
* :class:`EvaderEnv`: a Gymnasium ``Env`` training one evader against the
  library's pursuers (the area-minimizing policy by default).

Both step one measurement interval of :func:`pursuit.simulate` through
:class:`pursuit.simulation.EpisodeStepper`, so the same seed gives the same
episode (:mod:`pursuit.env._common`).  ``import pursuit`` never imports
Gymnasium or PettingZoo; this package does.
"""

from __future__ import annotations

try:
    import gymnasium
    import pettingzoo  # noqa: F401
except ImportError as exc:  # the optional extra is missing
    raise ImportError(
        f"pursuit.env needs Gymnasium and PettingZoo ({exc.name} is missing): pip install setmem-pursuit[rl]"
    ) from exc

from .evader_env import EvaderEnv
from .parallel import PursuitParallelEnv

__all__ = ["EVADER_ENV_ID", "EvaderEnv", "PursuitParallelEnv"]

#: Gymnasium id of :class:`EvaderEnv`: ``gymnasium.make(EVADER_ENV_ID, max_steps=...)``.
EVADER_ENV_ID = "pursuit/Evader-v0"
if EVADER_ENV_ID not in gymnasium.registry:
    gymnasium.register(EVADER_ENV_ID, entry_point="pursuit.env.evader_env:EvaderEnv")
