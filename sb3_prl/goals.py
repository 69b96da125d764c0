"""Old import path, kept working: ``sb3_prl.goals`` is :mod:`sb3_prl.core.goals`."""

import sys

from sb3_prl.core import goals as _module

sys.modules[__name__] = _module
