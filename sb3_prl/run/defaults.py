"""The run tooling's defaults, in a module that imports nothing.

The CLI states them in ``--help`` without loading torch or SB3 (``sb3-prl --help`` stays
fast), and :mod:`~sb3_prl.run.config` builds its ``TrainConfig`` from the same values.
"""

from __future__ import annotations

DEFAULT_EVAL_GAMES = 50
"""Greedy games of a final evaluation: train, evaluate and publish alike."""
DEFAULT_EVAL_FREQ_GAMES = 10
"""Greedy games of each evaluation during training (``--eval-freq``)."""
DEFAULT_CHECKPOINT_MINUTES = 10.0
"""Minutes of wall time between a run's checkpoints (each holds the replay buffer)."""
DEFAULT_KEEP_CHECKPOINTS = 2
"""The newest checkpoints a run keeps on disk."""
