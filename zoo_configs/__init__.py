"""sb3-prl's rl-zoo hyperparameter files, shipped in the wheel as ``sb3_prl.zoo_configs``.

They are the one source of hyperparameters: rl-zoo reads them with ``-conf`` and
``sb3-prl train`` reads the env's entry (see :func:`sb3_prl.run.zoo_files.zoo_entry`).
"""
