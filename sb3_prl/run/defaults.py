"""The run tooling's defaults, in a module that imports nothing.

The CLI states them in ``--help`` without loading torch or SB3 (``sb3-prl --help`` stays
fast), and :mod:`~sb3_prl.run.config` builds its ``TrainConfig`` from the same values.
"""

from __future__ import annotations

DEFAULT_EVAL_GAMES = 50
"""Greedy games of a final evaluation: train, evaluate and publish alike."""
DEFAULT_EVAL_FREQ_GAMES = 10
"""Greedy games of each evaluation during training (``--eval-freq``)."""
