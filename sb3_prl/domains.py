"""Old import path, kept working: ``sb3_prl.domains`` is :mod:`sb3_prl.planning.domains`."""

import sys

from sb3_prl.planning import domains as _module

sys.modules[__name__] = _module
