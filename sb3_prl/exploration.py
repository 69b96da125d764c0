"""Old import path, kept working: ``sb3_prl.exploration`` is :mod:`sb3_prl.learn.exploration`."""

import sys

from sb3_prl.learn import exploration as _module

sys.modules[__name__] = _module
