"""Old import path, kept working: ``sb3_prl.cli`` is :mod:`sb3_prl.run.cli`.

``python -m sb3_prl.cli`` still runs the command line.
"""

import sys

from sb3_prl.run import cli as _module

if __name__ == "__main__":
    sys.exit(_module.main())
sys.modules[__name__] = _module
