"""Old import path, kept working: ``sb3_prl.zoo`` is :mod:`sb3_prl.run.zoo`."""

import sys

from sb3_prl.run import zoo as _module

sys.modules[__name__] = _module
