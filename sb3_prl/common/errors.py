"""The errors that mean "what you gave cannot be used", as opposed to a bug.

The ``sb3-prl`` command prints these (and the planning layer's
:class:`~sb3_prl.planning.PlanningError`, missing files and unknown gymnasium ids) as one
line and exits with status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A config, hyperparameter, env kwarg, command-line value or file that cannot be used."""


class CheckpointWriteError(OSError):
    """A training checkpoint that cannot be written, mostly for a full disk: the run stops,
    and the checkpoint before it is left whole to resume from."""


class TrainingStopped(Exception):
    """SIGINT or SIGTERM stopped a training run, after it wrote the step's checkpoint.

    :param signum: the signal's number; the command exits with ``128 + signum``.
    """

    def __init__(self, message: str, signum: int) -> None:
        super().__init__(message)
        self.signum = signum
