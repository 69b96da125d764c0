"""Studies: experiments that train and evaluate many runs and write their records.

The generalisation study (:mod:`sb3_prl.studies.generalize`, the CLI's
``sb3-prl generalize``) trains on some MiniGrid layouts and sizes and plays unseen ones,
next to flat DQN and h-DQN. A study uses the envs and the learning room; the run tooling
(:mod:`sb3_prl.run`) only calls it.
"""
