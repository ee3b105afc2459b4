"""GRASP, GRASP-after-PUSH and PUSH outcomes of a stream of primitives, counted one way for training
(moving windows over the last ``window`` primitives of each kind, ``metrics.csv``) and evaluation
(one episode's totals, ``EpisodeRecord``).

The paper's training curves (Fig. 7a) plot GRASP success and GRASP-after-PUSH success: a GRASP
counts as after a PUSH when the primitive before it in the same episode was a PUSH. A PLACE adds
nothing here: its outcome shows in completion and in the PLACE error diagnostics.
"""

from __future__ import annotations

from collections import deque

from .actions import Primitive


class PrimitiveTally:
    """Outcomes of GRASPs, GRASPs right after a PUSH, and PUSHes, as booleans in arrival order.

    ``window=None`` keeps every outcome (an episode's totals); an int keeps the last ``window`` of
    each kind (the trainer's moving success rates).
    """

    def __init__(self, window: int | None = None):
        self.grasps: deque[bool] = deque(maxlen=window)
        self.grasps_after_push: deque[bool] = deque(maxlen=window)
        self.pushes: deque[bool] = deque(maxlen=window)

    def add(self, primitive: int, grasp_success: bool, push_success: bool, previous: int | None) -> None:
        """One executed primitive with its outcome; ``previous``: the primitive before it in the
        same episode (None at the episode's start)."""
        if primitive == Primitive.GRASP:
            self.grasps.append(bool(grasp_success))
            if previous == Primitive.PUSH:
                self.grasps_after_push.append(bool(grasp_success))
        elif primitive == Primitive.PUSH:
            self.pushes.append(bool(push_success))

    def rates(self) -> dict[str, float | None]:
        """The success rates (None where no primitive of that kind was counted)."""

        def mean(values: deque[bool]) -> float | None:
            return sum(values) / len(values) if values else None

        return dict(
            grasp_success_rate=mean(self.grasps),
            grasp_after_push_success_rate=mean(self.grasps_after_push),
            push_success_rate=mean(self.pushes),
        )

    def counts(self) -> dict[str, int]:
        """Totals, with the paper's planning steps: one per PUSH and one per GRASP (the PLACE that
        follows a successful GRASP adds nothing)."""
        return dict(
            steps=len(self.pushes) + len(self.grasps),
            pushes=len(self.pushes),
            grasps=len(self.grasps),
            grasp_successes=sum(self.grasps),
            grasps_after_push=len(self.grasps_after_push),
            grasp_successes_after_push=sum(self.grasps_after_push),
        )

    def state(self) -> dict[str, list[bool]]:
        """The outcomes as plain lists (what a checkpoint stores)."""
        return dict(grasps=list(self.grasps), grasps_after_push=list(self.grasps_after_push), pushes=list(self.pushes))

    def load(self, state: dict[str, list[bool]]) -> None:
        """Append the outcomes of ``state`` (from ``state()``)."""
        self.grasps.extend(state["grasps"])
        self.grasps_after_push.extend(state["grasps_after_push"])
        self.pushes.extend(state["pushes"])
