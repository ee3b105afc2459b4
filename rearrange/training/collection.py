"""Training's transitions from N simulator processes, through TorchRL's collectors.

``collection.workers: N > 1`` (``CollectionSection``) makes the trainer read its transitions from a
TorchRL ``Collector(num_collectors=N, sync=False)``: N simulators, each in its own process
(``backend: process``) or Ray actor (``backend: ray``), each stepping its own env with its own copy
of the learner's epsilon-greedy policy, one transition per batch. The learner takes one gradient
step per collected transition, as with one worker, and sends its weights (with epsilon, a buffer of
TorchRL's ``EGreedyModule``) to the workers every ``sync_every`` transitions: between two syncs a
worker acts with weights at most ``sync_every`` (plus the transitions in flight) steps old.

Scenario seeds: worker ``w`` of a run whose training seeds start at ``base`` plays
``base + w * (10_000 // N) + E``, ``+ 1``, ... where ``E`` is the number of episodes the run had
finished when the workers started, so that a resumed run plays new scenarios, not the ones before
its checkpoint. Episodes in flight when a run is killed are not in its checkpoint: a resumed
multi-worker run starts new episodes (one worker continues its episode exactly instead).
"""

from __future__ import annotations

import functools
from collections.abc import Iterator

import torch
from tensordict import TensorDictBase

from rearrange.envs.torchrl_env import RearrangeEnv, set_worker_threads
from rearrange.modules import RearrangeActor

# the training seed ranges of two runs' ``seed`` are 10_000 apart (Trainer): the workers share one
SEEDS_PER_RUN = 10_000


def worker_seeds(base: int, workers: int, episodes: int) -> list[int]:
    """The first scenario seed of each of ``workers`` workers, after ``episodes`` finished episodes."""
    block = SEEDS_PER_RUN // workers
    return [base + w * block + episodes for w in range(workers)]


def make_worker_env(env_config) -> RearrangeEnv:
    """A worker's env, in a process of one torch thread and one rasteriser thread (N workers share N cores)."""
    set_worker_threads()
    return RearrangeEnv(config=env_config)


class ParallelCollection:
    """An iterator of ``(stream, transition)`` from N workers: ``transition`` is one step of one env
    (batch size ``[]``, with its ``next``), ``stream`` the collector's trajectory id (one per
    episode, so successive transitions of one episode share it)."""

    def __init__(
        self, policy: torch.nn.Module, env_configs: list, transitions: int, backend: str, ray_address: str | None = None
    ):
        """One worker per entry of ``env_configs``, ``transitions`` (at least) in all."""
        from torchrl.collectors import Collector
        from torchrl.weight_update import SharedMemWeightSyncScheme

        factories = [functools.partial(make_worker_env, c) for c in env_configs]
        common = dict(
            create_env_fn=factories,
            policy=policy,
            num_collectors=len(factories),
            sync=False,
            frames_per_batch=1,
            total_frames=transitions,
        )
        if backend == "process":
            # workers see new weights only at update_policy_weights_ (never half an optimizer step)
            self.collector = Collector(
                **common, backend="process", weight_sync_schemes={"policy": SharedMemWeightSyncScheme(atomic=True)}
            )
        elif backend == "ray":
            try:
                import ray  # noqa: F401
            except ImportError:
                raise ValueError('collection.backend="ray" needs Ray: pip install -e ".[ray]"') from None
            self.collector = Collector(
                **common,
                backend="ray",
                backend_options=dict(
                    ray_init_config=dict(address=ray_address, include_dashboard=False, log_to_driver=False),
                    remote_configs=dict(num_cpus=1),  # one simulator per CPU, as eval's Ray actors
                ),
            )
        else:
            raise ValueError(f"collection.backend={backend!r} is not allowed: choose 'process' or 'ray'")
        self.policy = policy
        self._batches = iter(self.collector)

    def __iter__(self) -> Iterator[tuple[int, TensorDictBase]]:
        for batch in self._batches:
            for transition in batch.reshape(-1).unbind(0):
                yield int(transition["collector", "traj_ids"]), transition

    def sync_weights(self) -> None:
        """Send the learner's policy weights (and epsilon) to every worker; a worker's actor then
        empties its cached goal and pre-grasp features (``RearrangeActor.mark_weights_changed``)."""
        for module in self.policy.modules():
            if isinstance(module, RearrangeActor):
                module.mark_weights_changed()
        self.collector.update_policy_weights_()

    def close(self) -> None:
        self.collector.shutdown()
