"""Old import path, kept working: ``sb3_prl.evaluation`` is :mod:`sb3_prl.core.evaluation`."""

import sys

from sb3_prl.core import evaluation as _module

sys.modules[__name__] = _module
