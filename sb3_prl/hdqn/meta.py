"""Old import path, kept working: ``sb3_prl.meta`` is :mod:`sb3_prl.learn.hdqn.meta`."""

import sys

from sb3_prl.learn.hdqn import meta as _module

sys.modules[__name__] = _module
