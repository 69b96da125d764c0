"""The one Plan type that every planner returns.

A plan is a sequence of ground actions together with the symbolic states it predicts.
The predicted states are what lets the wrapper *advance* a plan without searching:
as long as the world goes where the plan said it would, no replanning is needed.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

State = frozenset[str]
"""A symbolic state: the set of fluent ground facts that hold, in pyperplan's
``"(predicate arg1 arg2)"`` spelling."""


@dataclass(frozen=True)
class GroundAction:
    """A ground STRIPS action, e.g. ``(move c1-1 c1-2)``, with its fluent facts.

    Static facts are compiled away by grounding, so preconditions and effects only
    mention facts that can change.
    """

    name: str
    preconditions: frozenset[str]
    add_effects: frozenset[str]
    del_effects: frozenset[str]
    cost: float = 1.0

    def applicable(self, state: State) -> bool:
        """Whether every precondition holds in ``state``."""
        return self.preconditions <= state

    def apply(self, state: State) -> State:
        """The successor state, with STRIPS semantics (delete first, then add)."""
        return (state - self.del_effects) | self.add_effects

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class Plan:
    """A sequence of ground actions from ``initial_state`` to a goal state.

    ``states[i]`` is the state before ``actions[i]``; ``states[-1]`` is the final state.
    """

    initial_state: State
    actions: tuple[GroundAction, ...]
    states: tuple[State, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        states = [self.initial_state]
        for action in self.actions:
            if not action.applicable(states[-1]):
                missing = sorted(action.preconditions - states[-1])
                raise ValueError(f"plan action {action.name} is not applicable: missing {missing}")
            states.append(action.apply(states[-1]))
        object.__setattr__(self, "states", tuple(states))

    @property
    def cost(self) -> float:
        """The sum of the actions' costs (the plan's length for unit costs)."""
        return float(sum(action.cost for action in self.actions))

    @property
    def final_state(self) -> State:
        """The state the plan predicts once all its actions are done."""
        return self.states[-1]

    def suffix(self, start: int) -> Plan:
        """The rest of the plan from step ``start``: itself a plan from ``states[start]``."""
        return Plan(self.states[start], self.actions[start:])

    def names(self) -> list[str]:
        """The actions' names in order, e.g. ``["(move c1-1 c1-2)", "(pickup c1-2)"]``."""
        return [action.name for action in self.actions]

    def __len__(self) -> int:
        return len(self.actions)

    def __iter__(self) -> Iterator[GroundAction]:
        return iter(self.actions)

    def __getitem__(self, index: int) -> GroundAction:
        return self.actions[index]

    @classmethod
    def from_actions(cls, initial_state: State, actions: Sequence[GroundAction]) -> Plan:
        """A plan from any sequence of actions and any set of facts.

        :raises ValueError: if an action is not applicable where the plan reaches it.
        """
        return cls(frozenset(initial_state), tuple(actions))
