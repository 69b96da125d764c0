"""Old import path, kept working: ``sb3_prl.sources`` is :mod:`sb3_prl.run.sources`."""

import sys

from sb3_prl.run import sources as _module

sys.modules[__name__] = _module
