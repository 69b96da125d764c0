"""The thin gym layer of PRL: the wrapper, goals and reward, snapshots, the game loop.

It composes the planning layer and the detectors over any gymnasium env; the learning
levers (:mod:`sb3_prl.learn`) and the run tooling (:mod:`sb3_prl.run`) sit on top.
"""
