"""Old import path, kept working: ``sb3_prl.callbacks`` is :mod:`sb3_prl.learn.callbacks`."""

import sys

from sb3_prl.learn import callbacks as _module

sys.modules[__name__] = _module
