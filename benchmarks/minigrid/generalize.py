"""Zero-shot generalisation on MiniGrid: train on some layouts, test on unseen and larger ones.

The study is :mod:`sb3_prl.studies.generalize` (its docstring says what it measures); this
script runs it from a source checkout, as ``sb3-prl generalize`` does anywhere::

    python benchmarks/minigrid/generalize.py --steps 100000      # writes benchmarks/results/
    python benchmarks/minigrid/generalize.py --help              # every option

Every record of the result names the command that made it.
"""

from __future__ import annotations

import sys

from sb3_prl.studies.generalize import main

if __name__ == "__main__":
    sys.exit(main(prog="python benchmarks/minigrid/generalize.py"))
