"""Old import path, kept working: ``sb3_prl.hdqn`` is :mod:`sb3_prl.learn.hdqn.hdqn`."""

import sys

from sb3_prl.learn.hdqn import hdqn as _module

sys.modules[__name__] = _module
