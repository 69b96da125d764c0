"""Old import path, kept working: ``sb3_prl.buffers`` is :mod:`sb3_prl.learn.buffers`."""

import sys

from sb3_prl.learn import buffers as _module

sys.modules[__name__] = _module
