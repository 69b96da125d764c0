"""Old import path, kept working: ``sb3_prl.run_folder`` is :mod:`sb3_prl.run.run_folder`."""

import sys

from sb3_prl.run import run_folder as _module

sys.modules[__name__] = _module
