"""Old import path, kept working: ``sb3_prl.snapshots`` is :mod:`sb3_prl.core.snapshots`."""

import sys

from sb3_prl.core import snapshots as _module

sys.modules[__name__] = _module
