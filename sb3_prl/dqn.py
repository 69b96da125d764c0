"""Old import path, kept working: ``sb3_prl.dqn`` is :mod:`sb3_prl.learn.dqn`."""

import sys

from sb3_prl.learn import dqn as _module

sys.modules[__name__] = _module
