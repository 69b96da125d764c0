"""Old import path, kept working: ``sb3_prl.training`` is :mod:`sb3_prl.run.training`."""

import sys

from sb3_prl.run import training as _module

sys.modules[__name__] = _module
