"""Old import path, kept working: ``sb3_prl.layouts`` is :mod:`sb3_prl.planning.layouts`."""

import sys

from sb3_prl.planning import layouts as _module

sys.modules[__name__] = _module
