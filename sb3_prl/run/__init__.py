"""The run tooling on top of the library: config, envs, models, training, zoo, publish, cli.

Also the zero-shot study (:mod:`~sb3_prl.studies.generalize`) that ``sb3-prl generalize``
runs. Nothing in the library imports this room, and it never executes a benchmark script.
"""
