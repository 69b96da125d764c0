"""The run tooling on top of the library: config, envs, models, training, zoo, publish, cli.

Nothing in the library imports it, and it never executes a benchmark script.
"""
