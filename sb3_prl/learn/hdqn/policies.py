"""Goal-conditioned Q-networks for the goal-augmented Dict observations of PRL and h-DQN.

The controller of h-DQN (Kulkarni et al. 2016) estimates ``Q(s, g, a)``: the value of
action ``a`` in state ``s`` when the current subgoal is ``g``. The goal enters the
network the way the paper feeds it: its encoding (``desired_goal``) is joined to the
features of the state (the features of ``observation``, plus ``achieved_goal``, the
symbolic state's encoding). The trunk over ``observation`` is SB3's ``NatureCNN`` for
image observations and a flatten otherwise, followed by the MLP of ``net_arch``.

Two ways to read out the Q-values (``heads``):

``"single"`` (default)
    One MLP over ``[state features, desired_goal]`` with one output per action: the
    paper's architecture. The goal can interact with the state in every hidden layer.

``"per_subgoal"``
    One head of action values per goal slot, on an MLP over the state features only.
    The set of subgoals is not known when the network is built, but the slots of the
    goal encoding are, so a head belongs to a *fact*: ``head_i(s)`` values reaching fact
    ``i``. A subgoal's Q-values are the mean of the heads of the facts it requires,
    ``Q(s, g, a) = sum_{i: g_i = +1} head_i(s)[a] / #{i: g_i = +1}``. A subgoal that
    requires nothing uses the heads of the facts it forbids (``g_i = -1``), and an empty
    goal the mean of all heads. Subgoals that share a required fact (every move into
    the same cell) share its head, which is sound because a controller episode ends as
    soon as the symbolic state changes: what is left to learn is how to reach the fact.

The meta-controller's :class:`MetaPolicy` values subgoals instead of actions, on the meta
state (``observation`` and ``achieved_goal``), with the mask of the subgoals allowed there
in its observation: its Q-network masks its own values, so that the TD target of SB3's
DQN update maximises over the allowed subgoals only.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.preprocessing import get_flattened_obs_dim, is_image_space
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, NatureCNN, create_mlp
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.dqn.policies import DQNPolicy, MultiInputPolicy, QNetwork
from torch import nn

from sb3_prl.common import contract as keys

Heads = Literal["single", "per_subgoal"]
HEADS: tuple[str, ...] = ("single", "per_subgoal")
META_KEYS: tuple[str, ...] = (keys.OBSERVATION, keys.ACHIEVED_GOAL)
MASK_KEY = "subgoal_mask"


def check_goal_space(observation_space: spaces.Space) -> spaces.Dict:
    """The space itself if it is PRL's goal-augmented Dict, else a clear error.

    :param observation_space: the space to check; PlannerGuidedWrapper produces the
        expected one, and a wrong space would otherwise fail deep inside torch.
    """
    if not isinstance(observation_space, spaces.Dict) or set(observation_space.spaces) != set(
        keys.GOAL_KEYS
    ):
        raise ValueError(
            "HDQNPolicy needs a Dict observation space with exactly the keys "
            f"{list(keys.GOAL_KEYS)} (wrap the env in PlannerGuidedWrapper); "
            f"got {observation_space}"
        )
    achieved, desired = observation_space[keys.ACHIEVED_GOAL], observation_space[keys.DESIRED_GOAL]
    if not (isinstance(achieved, spaces.Box) and isinstance(desired, spaces.Box)):
        raise ValueError("achieved_goal and desired_goal must be Box spaces")
    if achieved.shape != desired.shape or len(desired.shape) != 1:
        raise ValueError(
            "achieved_goal and desired_goal must be vectors of one shape, got "
            f"{achieved.shape} and {desired.shape}"
        )
    return observation_space


class GoalStateExtractor(BaseFeaturesExtractor):
    """Features ``[trunk(observation), achieved_goal, desired_goal]``, state first.

    The state part comes first and its width is :attr:`state_dim`, so a Q-network can
    split the goal off again (``per_subgoal`` heads do).

    :param observation_space: PRL's goal-augmented Dict space.
    :param cnn_output_dim: features of the ``NatureCNN`` when ``observation`` is an image
        (512 as in the Nature DQN, the network h-DQN's controller builds on).
    :param normalized_image: treat ``observation`` as an image already scaled to [0, 1]
        (disables SB3's dtype and bounds checks), as SB3's extractors do.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        cnn_output_dim: int = 512,
        normalized_image: bool = False,
    ) -> None:
        check_goal_space(observation_space)
        base_space = observation_space[keys.OBSERVATION]
        goal_shape = observation_space[keys.DESIRED_GOAL].shape
        assert goal_shape is not None  # check_goal_space: a vector
        goal_dim = int(goal_shape[0])
        self.is_image = is_image_space(base_space, normalized_image=normalized_image)
        base_dim = cnn_output_dim if self.is_image else get_flattened_obs_dim(base_space)
        super().__init__(observation_space, features_dim=base_dim + 2 * goal_dim)
        self.trunk: nn.Module
        if self.is_image:
            assert isinstance(base_space, spaces.Box)
            self.trunk = NatureCNN(
                base_space, features_dim=cnn_output_dim, normalized_image=normalized_image
            )
        else:
            self.trunk = nn.Flatten()
        self.goal_dim = goal_dim
        self.state_dim = base_dim + goal_dim

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        return th.cat(
            [
                self.trunk(observations[keys.OBSERVATION]),
                th.flatten(observations[keys.ACHIEVED_GOAL], start_dim=1),
                th.flatten(observations[keys.DESIRED_GOAL], start_dim=1),
            ],
            dim=1,
        )


def subgoal_head_weights(desired_goal: th.Tensor) -> th.Tensor:
    """Which per-fact heads answer for each goal in the batch, as row-normalised weights.

    :param desired_goal: a batch of goal encodings (1 must hold, -1 must not, 0 free).
    :return: weights of shape ``desired_goal.shape``: the required facts, else the
        forbidden ones, else all slots, each row summing to 1.
    """
    required = (desired_goal > 0.5).float()
    forbidden = (desired_goal < -0.5).float()
    weights = th.where(required.sum(dim=1, keepdim=True) > 0, required, forbidden)
    weights = th.where(weights.sum(dim=1, keepdim=True) > 0, weights, th.ones_like(weights))
    return weights / weights.sum(dim=1, keepdim=True)


class GoalQNetwork(QNetwork):
    """``Q(s, g, .)`` from :class:`GoalStateExtractor` features, with one or per-fact heads.

    :param heads: ``"single"`` or ``"per_subgoal"``, see the module docstring.
    :param kwargs: SB3 :class:`~stable_baselines3.dqn.policies.QNetwork` arguments.
    """

    features_extractor: GoalStateExtractor

    def __init__(self, *args: Any, heads: Heads = "single", **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if heads not in HEADS:
            raise ValueError(f"heads must be one of {HEADS}, got {heads!r}")
        if not isinstance(self.features_extractor, GoalStateExtractor):
            raise TypeError(
                "GoalQNetwork needs a GoalStateExtractor (or subclass) to split state from "
                f"goal, got {type(self.features_extractor).__name__}"
            )
        self.heads = heads
        if heads == "per_subgoal":
            extractor = self.features_extractor
            n_actions = int(self.action_space.n)
            layers = create_mlp(
                extractor.state_dim,
                extractor.goal_dim * n_actions,
                self.net_arch,
                self.activation_fn,
            )
            self.q_net = nn.Sequential(*layers)

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        features = self.extract_features(obs, self.features_extractor)
        if self.heads == "single":
            return self.q_net(features)
        state_dim = self.features_extractor.state_dim
        state, goal = features[:, :state_dim], features[:, state_dim:]
        per_fact = self.q_net(state).view(features.shape[0], goal.shape[1], -1)
        return th.einsum("bf,bfa->ba", subgoal_head_weights(goal), per_fact)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "heads": self.heads}


class HDQNPolicy(DQNPolicy):
    """The goal-conditioned controller policy of h-DQN, for SB3's DQN and :class:`HDQN`.

    ``DQN(HDQNPolicy, env)`` works on any PlannerGuidedWrapper-wrapped env; saving and
    loading go through SB3 unchanged. Paper: Kulkarni, Narasimhan, Saeedi, Tenenbaum,
    "Hierarchical Deep Reinforcement Learning: Integrating Temporal Abstraction and
    Intrinsic Motivation", NeurIPS 2016, https://arxiv.org/abs/1604.06057

    :param observation_space: PRL's goal-augmented Dict space
        (``observation``, ``achieved_goal``, ``desired_goal``).
    :param action_space: the env's discrete actions.
    :param lr_schedule: learning rate schedule, as for any DQN policy.
    :param net_arch: hidden layers after the goal is joined to the state; default
        ``[64, 64]`` for vector observations and ``[256]`` behind the CNN of images: at
        least one hidden layer, or the goal could only shift the action values.
    :param activation_fn: activation of the hidden layers.
    :param heads: ``"single"`` (one head on state and goal, as in the paper) or
        ``"per_subgoal"`` (one head per goal fact on the state alone); see the module
        docstring for how a goal picks its heads.
    :param features_extractor_class: a :class:`GoalStateExtractor` (or subclass): the Q-network
        must know where the state features end and the goal begins.
    :param features_extractor_kwargs: arguments of the extractor, e.g. ``cnn_output_dim``.
    :param normalize_images: divide image observations by 255, as SB3 does.
    :param optimizer_class: the optimizer, Adam by default.
    :param optimizer_kwargs: its arguments, besides the learning rate.
    """

    q_net: GoalQNetwork
    q_net_target: GoalQNetwork

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        heads: Heads = "single",
        features_extractor_class: type[BaseFeaturesExtractor] = GoalStateExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
    ) -> None:
        check_goal_space(observation_space)
        if heads not in HEADS:
            raise ValueError(f"heads must be one of {HEADS}, got {heads!r}")
        if not issubclass(features_extractor_class, GoalStateExtractor):
            raise TypeError(
                "features_extractor_class must be GoalStateExtractor or a subclass, got "
                f"{features_extractor_class.__name__}"
            )
        if net_arch is None:
            normalized = (features_extractor_kwargs or {}).get("normalized_image", False)
            image = is_image_space(observation_space[keys.OBSERVATION], normalized_image=normalized)
            net_arch = [256] if image else [64, 64]
        self.heads = heads  # read by make_q_net(), which DQNPolicy.__init__ calls
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=net_arch,
            activation_fn=activation_fn,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
        )

    def make_q_net(self) -> GoalQNetwork:
        """The goal-conditioned Q-network of this policy's ``heads``."""
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return GoalQNetwork(**net_args, heads=self.heads).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "heads": self.heads}


def meta_space(goal_space: spaces.Dict, n_subgoals: int) -> spaces.Dict:
    """The meta-controller's observations: the meta state, and which subgoals are allowed.

    :param goal_space: PRL's goal-augmented Dict space, whose meta-state keys are kept.
    :param n_subgoals: subgoals to choose among, one mask slot each (1: allowed).
    """
    mask = spaces.Box(0.0, 1.0, shape=(n_subgoals,), dtype=np.float32)
    return spaces.Dict({**{key: goal_space[key] for key in META_KEYS}, MASK_KEY: mask})


def masked_q_values(q_values: th.Tensor, mask: th.Tensor) -> th.Tensor:
    """``-inf`` for the subgoals ``mask`` forbids; all 0 where it allows none (nothing is
    left to choose there, so nothing is left to gain)."""
    allowed = mask > 0.5
    masked = q_values.masked_fill(~allowed, -th.inf)
    return th.where(allowed.any(dim=1, keepdim=True), masked, th.zeros_like(q_values))


class MaskedQNetwork(QNetwork):
    """``Q(s, g)`` over subgoals ``g``, masked by the observation's ``subgoal_mask``."""

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        assert isinstance(obs, dict)
        return masked_q_values(super().forward(obs), obs[MASK_KEY])


class MetaPolicy(MultiInputPolicy):
    """The meta-controller's DQN policy: SB3's ``MultiInputPolicy`` on the meta state,
    masked to the subgoals allowed (see the module docstring).

    :param observation_space: :func:`meta_space`'s Dict; the mask is not a feature.
    :param action_space: one action per subgoal.
    :param lr_schedule: learning rate schedule.
    :param kwargs: SB3 :class:`~stable_baselines3.dqn.policies.MultiInputPolicy`
        arguments, e.g. ``net_arch``.
    """

    q_net: MaskedQNetwork
    q_net_target: MaskedQNetwork

    def __init__(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        **kwargs: Any,
    ) -> None:
        if MASK_KEY not in observation_space.spaces:
            raise ValueError(f"MetaPolicy needs a {MASK_KEY!r} in its observations (meta_space)")
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def make_features_extractor(self) -> BaseFeaturesExtractor:
        """The extractor of SB3's MultiInputPolicy over the meta state, the mask left out."""
        assert isinstance(self.observation_space, spaces.Dict)
        state = {k: space for k, space in self.observation_space.spaces.items() if k != MASK_KEY}
        return self.features_extractor_class(spaces.Dict(state), **self.features_extractor_kwargs)

    def make_q_net(self) -> MaskedQNetwork:
        """SB3's Q-network of this policy, its values masked."""
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return MaskedQNetwork(**net_args).to(self.device)
