"""Old import path, kept working: ``sb3_prl.publish`` is :mod:`sb3_prl.run.publish`."""

import sys

from sb3_prl.run import publish as _module

sys.modules[__name__] = _module
