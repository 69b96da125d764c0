"""Old import path, kept working: ``sb3_prl.curriculum`` is :mod:`sb3_prl.learn.curriculum`."""

import sys

from sb3_prl.learn import curriculum as _module

sys.modules[__name__] = _module
