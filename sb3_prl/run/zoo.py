"""Running rl-zoo with sb3-prl's envs and algorithms (``sb3-prl zoo train|enjoy``).

:func:`register_algos` adds ``hdqn`` and ``prl_dqn`` to rl-zoo's tables at run time,
rl-zoo itself unpatched, and :func:`run_zoo` runs ``rl_zoo3.train`` or ``rl_zoo3.enjoy``
after refusing a misspelt hyperparameter. The rest of the glue has a module each,
imported from there:
:mod:`~sb3_prl.run.zoo_files` (rl-zoo's YAML and run folders),
:mod:`~sb3_prl.run.hyperparams` (their values as constructor arguments),
:mod:`~sb3_prl.run.game_metrics` (the game count) and :mod:`~sb3_prl.run.sweeps` (``prl_dqn``'s
sampler and converter).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sb3_prl.common.errors import ConfigError
from sb3_prl.run.sweeps import convert_prl_dqn_params, sample_prl_dqn_params
from sb3_prl.run.zoo_files import read_yaml, split_entry

__all__ = ["check_zoo_conf", "register_algos", "run_zoo"]


def register_algos() -> None:
    """Add ``hdqn`` and ``prl_dqn`` to rl-zoo's algorithms, sampler and converter tables
    (idempotent): rl-zoo's documented extension points, rl-zoo itself untouched.

    rl-zoo evaluates a ``replay_buffer_class`` written as a string in its own module,
    so ``sb3_prl`` is made a name there too: the zoo entries' n-step buffer
    (``sb3_prl.learn.buffers.DictNStepReplayBuffer``) then resolves under ``sb3-prl zoo``.
    """
    import rl_zoo3
    import rl_zoo3.exp_manager
    import rl_zoo3.hyperparams_opt
    import rl_zoo3.utils

    import sb3_prl.learn.buffers  # binds sb3_prl, with the attribute path the entries name
    from sb3_prl.learn.dqn import PRLDQN
    from sb3_prl.learn.hdqn import HDQN

    vars(rl_zoo3.exp_manager).setdefault("sb3_prl", sb3_prl)

    for table in (rl_zoo3.utils.ALGOS, rl_zoo3.ALGOS):
        table.setdefault("hdqn", HDQN)
        table.setdefault("prl_dqn", PRLDQN)
    samplers: Any = rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER
    converters: Any = rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER
    samplers.setdefault("prl_dqn", sample_prl_dqn_params)
    converters.setdefault("prl_dqn", convert_prl_dqn_params)


def _option(args: Sequence[str], *names: str) -> str | None:
    """The value of the last of ``names`` in an argv (``--x v`` or ``--x=v``)."""
    found = None
    for i, arg in enumerate(args):
        for name in names:
            if arg == name and i + 1 < len(args):
                found = args[i + 1]
            elif arg.startswith(name + "="):
                found = arg.split("=", 1)[1]
    return found


def check_zoo_conf(args: Sequence[str]) -> None:
    """Refuse a ``-conf`` YAML whose entry for ``--env`` has a key the algorithm does not
    take, before rl-zoo makes its log folder (rl-zoo fails only inside the constructor,
    with a traceback, and leaves ``logs/<algo>/<env>_N`` behind)."""
    from rl_zoo3 import ALGOS as ZOO_ALGOS

    from sb3_prl.common.kwargs import accepted_keywords, unknown_keywords_message

    conf = _option(args, "-conf", "--conf-file")
    env_id = _option(args, "--env")
    algo = _option(args, "--algo") or "ppo"
    if conf is None or env_id is None or not conf.endswith((".yml", ".yaml")):
        return
    path = Path(conf)
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found (-conf)")
    entries = read_yaml(path)
    if not isinstance(entries, Mapping):
        raise ConfigError(f"{path}: expected a mapping of env ids to hyperparameters")
    entry = entries.get(env_id)
    if not isinstance(entry, Mapping) or algo not in ZOO_ALGOS:
        return  # rl-zoo says so itself
    _, kwargs = split_entry(entry)
    message = unknown_keywords_message(kwargs, accepted_keywords(ZOO_ALGOS[algo]), algo)
    if message:
        raise ConfigError(f"{path}: {env_id}: {message}")
    rate = kwargs.get("learning_rate")
    if isinstance(rate, str) and rate.count("_") > 1:  # rl-zoo would fail to unpack it
        raise ConfigError(
            f"{path}: {env_id}: learning_rate={rate!r}: rl-zoo reads a number or lin_X only; "
            "for a rate that decays to a floor write learning_rate: X with "
            "learning_rate_decay: {final: Y, fraction: F} (prl_dqn and hdqn take it)"
        )


def run_zoo(command: str, args: Sequence[str]) -> int:
    """Run ``rl_zoo3.train`` or ``rl_zoo3.enjoy`` with ``args``, sb3_prl's envs imported,
    its algorithms registered and one torch thread unless ``--num-threads`` says otherwise
    (PRL's networks are small: on few cores, more threads only contend)."""
    register_algos()
    if command == "train":
        check_zoo_conf(args)  # a misspelt key: one line, and no run folder made
    argv = [f"rl_zoo3.{command}", *args]
    if "--gym-packages" not in args:
        argv += ["--gym-packages", "sb3_prl"]
    if "--num-threads" not in args:
        argv += ["--num-threads", "1"]
    saved, sys.argv = sys.argv, argv
    try:
        if command == "train":
            from rl_zoo3.train import train

            train()
        else:
            from rl_zoo3.enjoy import enjoy

            enjoy()
    finally:
        sys.argv = saved
    return 0
