"""Old import path, kept working: ``sb3_prl.hdqn`` is :mod:`sb3_prl.learn.hdqn`."""

from sb3_prl.learn.hdqn import *  # noqa: F403
from sb3_prl.learn.hdqn import __all__  # noqa: F401
