"""Old import path, kept working: ``sb3_prl.video`` is :mod:`sb3_prl.run.video`."""

import sys

from sb3_prl.run import video as _module

sys.modules[__name__] = _module
