"""Old import path, kept working: ``sb3_prl.safe_load`` is :mod:`sb3_prl.run.safe_load`."""

import sys

from sb3_prl.run import safe_load as _module

sys.modules[__name__] = _module
