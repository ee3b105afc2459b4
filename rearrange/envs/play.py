"""The one stepping loop: a policy chooses each step's action, the env runs it.

Every loop over steps in the library goes through ``play``: an evaluation episode, the demo and
``rearrange bench env`` (all three through ``rearrange.evaluation.run_episode``), and training in
one process (``rearrange.training.Trainer``, which learns between two steps). Training with
several workers collects through TorchRL's collectors instead (``rearrange.training.collection``).
"""

from __future__ import annotations

from typing import Callable, Iterator

from tensordict import TensorDictBase


def play(
    env, policy: Callable, td: TensorDictBase | None = None, observer=None, *, continuing: bool = False
) -> Iterator[tuple[TensorDictBase, TensorDictBase | None]]:
    """Step ``env`` with ``policy`` from ``td`` (None: ``env.reset()`` first), one step per item.

    Yields ``(step, following)``: the step's TensorDict (its action, with the outcome under
    ``next``) and the observation the next step starts from. At the end of an episode
    (``("next", "done")``) the loop stops, with ``following`` None, or with ``continuing=True`` it
    resets the env and goes on, with ``following`` the new episode's first observation. Nothing
    runs ahead of the consumer: a step is played when the next item is asked for.

    ``policy(td)`` returns the observation with its ``action``. ``observer`` may have
    ``on_reset(td)`` (after each reset), ``on_action(td)`` (the chosen action, before the
    primitive runs) and ``on_step(step)``.
    """

    def notify(name: str, data: TensorDictBase) -> None:
        hook = getattr(observer, name, None)
        if hook is not None:
            hook(data)

    if td is None:
        td = env.reset()
        notify("on_reset", td)
    while True:
        td = policy(td)
        notify("on_action", td)
        step = env.step(td)
        notify("on_step", step)
        if not bool(step["next", "done"].item()):
            following = step["next"]
        elif continuing:
            following = env.reset()
            notify("on_reset", following)
        else:
            yield step, None
            return
        yield step, following
        td = following
