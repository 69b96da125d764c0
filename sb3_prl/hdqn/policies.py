"""Old import path, kept working: ``sb3_prl.policies`` is :mod:`sb3_prl.learn.hdqn.policies`."""

import sys

from sb3_prl.learn.hdqn import policies as _module

sys.modules[__name__] = _module
