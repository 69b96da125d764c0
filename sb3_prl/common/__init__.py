"""Pieces shared by every room above the planning layer; nothing here imports gymnasium.

- :mod:`~sb3_prl.common.contract`: what a PRL env tells the algorithms, callbacks and
  game loops that read it (info keys, :class:`SubgoalOutcome`, :class:`GameEpisode`),
  and what they may ask of it.
- :mod:`~sb3_prl.common.imports`: the ``"module:name"`` importer of YAML configs.
"""

from sb3_prl.common.contract import (
    ATTEMPT_OUTCOMES,
    GameEpisode,
    Predictor,
    SubgoalChooser,
    SubgoalEnv,
    SubgoalOutcome,
    attempt_outcome,
)

__all__ = [
    "ATTEMPT_OUTCOMES",
    "GameEpisode",
    "Predictor",
    "SubgoalChooser",
    "SubgoalEnv",
    "SubgoalOutcome",
    "attempt_outcome",
]
