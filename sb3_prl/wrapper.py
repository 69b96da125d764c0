"""Old import path, kept working: ``sb3_prl.wrapper`` is :mod:`sb3_prl.core.wrapper`."""

import sys

from sb3_prl.core import wrapper as _module

sys.modules[__name__] = _module
