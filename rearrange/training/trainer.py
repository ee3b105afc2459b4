"""Self-supervised deep Q-learning from trial and error, one primitive per iteration (paper Sec. III).

Each iteration: the epsilon-greedy actor picks a legal action from the Q maps; the env executes it;
the transition is learned from at once together with ``replay.batch_size - 1`` transitions drawn by
TD-error priority (VPG's experience replay); then it joins the replay buffer. Episodes reset when
completed, truncated or an object falls off. Every ``checkpoint_every`` iterations the whole state
(network, optimizer, replay buffer, RNG states, env episode, counters, config) is checkpointed, so
``rearrange train --resume RUN_DIR`` continues from the last checkpoint after any interruption.

With ``collection.workers: N > 1`` the transitions come from N simulator processes instead
(``rearrange.training.collection``); an iteration is then one collected transition and its one
gradient step, and a resumed run starts new episodes in its workers.
"""

from __future__ import annotations

import json
import random
import time
from collections import deque
from dataclasses import replace
from pathlib import Path

import numpy as np
import psutil
import torch
from tensordict import TensorDict
from torchrl.objectives import HardUpdate, SoftUpdate
from torchrl.objectives.utils import ValueEstimators

from rearrange.envs import RearrangeEnv
from rearrange.envs.actions import decode_action
from rearrange.envs.play import play
from rearrange.envs.tally import PrimitiveTally
from rearrange.modules import QNetConfig, RearrangeActor, RearrangeQNet, action_spec, add_exploration
from rearrange.objectives import RearrangementLoss

from .checkpoint import CheckpointManager
from .collection import SEEDS_PER_RUN, ParallelCollection, worker_seeds
from .config import RESUME_OVERRIDABLE, TrainConfig, config_differences, config_from_dict
from .hindsight import GraspHindsight, PlaceHindsight
from .replay import compress, decompress, make_replay_buffer
from .tracking import RunLogger

PRIORITY_WEIGHT = "priority_weight"  # TorchRL's key for a prioritized sample's importance weight (the loss reads it)


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError):
        raise ValueError(f"device={name!r} is not a torch device: 'auto', 'cpu', 'cuda' or 'cuda:N'") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device={name!r} was asked for but CUDA is not available: use 'cpu' or 'auto'")
    return device


def make_env(cfg: TrainConfig, seed: int, **overrides) -> RearrangeEnv:
    return RearrangeEnv(config=cfg.env_config(seed, **overrides))


def build_qnet(model: QNetConfig, device: torch.device) -> RearrangeQNet:
    return RearrangeQNet(replace(model, device=str(device)))


def build_actor(cfg: TrainConfig, qnet: RearrangeQNet, device: torch.device) -> RearrangeActor:
    """The greedy actor of a run's config (its ``policy`` section) over ``RearrangeEnv``'s actions."""
    p = cfg.env.heightmap_pixels
    return RearrangeActor(
        qnet,
        action_spec(cfg.model.num_rotations, p, p),
        rotation_mask_key="rotation_mask",
        skip_tried_radius=cfg.policy.skip_radius_pixels(cfg.env.workspace_size, p),
        goal_match=cfg.policy.goal_match(cfg.model),
        device=device,
    )


class Trainer:
    """Owns the env, the Q network, the actor, the loss, the optimizer, the replay buffer, the
    logger and the checkpoints of one run directory."""

    def __init__(self, cfg: TrainConfig, run_dir: str | Path, resume: bool = False, trust_checkpoint: bool = False):
        """``resume=True`` continues ``run_dir`` from its newest good checkpoint, whose config must
        equal ``cfg`` but for ``RESUME_OVERRIDABLE``; ``trust_checkpoint`` lets it read a checkpoint
        of format 1 (see ``rearrange.training.checkpoint``). Everything is checked and built before
        anything is written: a refused run leaves ``run_dir`` exactly as it was."""
        self.cfg, self.run_dir = cfg, Path(run_dir)
        self.trust_checkpoint = trust_checkpoint
        resume_from = self._resume_point(cfg) if resume else None
        self.device = resolve_device(cfg.device)
        if cfg.num_threads is not None:  # oversubscribed CPU threads are many times slower
            torch.set_num_threads(cfg.num_threads)
        random.seed(cfg.seed)
        np.random.seed(cfg.seed)
        torch.manual_seed(cfg.seed)
        # absent ImageNet weights fail here, before any write; a resumed run takes its weights from the checkpoint
        self.qnet = build_qnet(cfg.model if resume_from is None else replace(cfg.model, weights=None), self.device)
        # training scenarios come from their own seed range, disjoint from evaluation's default seeds
        self.seed_base = 1_000_000 + SEEDS_PER_RUN * cfg.seed
        # with several workers the simulators live in the collector's processes (run)
        self.env = make_env(cfg, seed=self.seed_base) if cfg.collection.workers == 1 else None
        self.actor = build_actor(cfg, self.qnet, self.device)
        x = cfg.exploration
        self.policy = add_exploration(self.actor, x.eps_init, x.eps_end, x.anneal_iterations, device=self.device)
        self.loss = RearrangementLoss(
            self.qnet, symmetric_grasp=cfg.loss.symmetric_grasp, delay_value=cfg.loss.gamma > 0
        )
        self.target_updater = None
        if cfg.loss.gamma > 0:
            self.loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.loss.gamma)
            self.target_updater = (
                SoftUpdate(self.loss, tau=cfg.loss.tau)
                if cfg.loss.target_update == "soft"
                else HardUpdate(self.loss, value_network_update_interval=cfg.loss.hard_update_every)
            )
        params = [q for q in self.qnet.parameters() if q.requires_grad]
        o = cfg.optim
        self.optimizer = (
            torch.optim.SGD(params, lr=o.lr, momentum=o.momentum, weight_decay=o.weight_decay)
            if o.name == "sgd"
            else torch.optim.Adam(params, lr=o.lr, weight_decay=o.weight_decay)
        )
        self.replay = make_replay_buffer(cfg.replay.capacity, cfg.replay.alpha, cfg.replay.beta)
        self.hindsight = GraspHindsight(cfg.replay.hindsight_grasps, cfg.env.rewards)
        self.place_hindsight = PlaceHindsight(cfg.replay.hindsight_places, cfg.env.rewards)
        self.checkpoints = CheckpointManager(self.run_dir, keep=cfg.keep_checkpoints)

        self.iteration = 0
        self.episodes = 0
        # wall seconds of this process's iterations in their three parts (``rearrange bench train``)
        self.seconds = dict(env=0.0, decision=0.0, learn=0.0)
        self.startup_seconds = 0.0  # starting the collection workers (collection.workers > 1)
        w = cfg.logging.window
        self.tally = PrimitiveTally(window=w)  # GRASP, GRASP-after-PUSH and PUSH success windows
        self.episode_outcomes: deque = deque(maxlen=20)  # (completed, steps)
        self.previous_primitive: int | None = None
        self.td = None
        if resume_from is not None:
            try:
                self._restore(*resume_from)
            except Exception:
                self.close()
                raise
        elif resume:
            print(f"no checkpoint in {self.run_dir}: starting from iteration 0")
        # the first write to the run directory: everything above has been checked
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))
        self.logger = RunLogger(
            self.run_dir,
            cfg.name,
            cfg.logging.project,
            cfg.logging.wandb,
            cfg.to_dict(),
            resume_from=None if resume_from is None else self.iteration,
        )

    # ---------------------------------------------------------------- checkpoints
    def state(self) -> dict:
        return dict(
            iteration=self.iteration,
            episodes=self.episodes,
            config=self.cfg.to_dict(),
            qnet=self.qnet.state_dict(),
            loss=self.loss.state_dict(),
            policy=self.policy.state_dict(),
            optimizer=self.optimizer.state_dict(),
            env=None if self.env is None else self.env.save_episode(),
            previous_primitive=self.previous_primitive,
            hindsight_scenes=self.hindsight.state(),
            hindsight_lifted_from=self.place_hindsight.state(),
            windows=dict(**self.tally.state(), episode_outcomes=list(self.episode_outcomes)),
            rng=dict(
                torch=torch.get_rng_state(),
                numpy=np.random.get_state(),
                python=random.getstate(),
                cuda=torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
            ),
        )

    def save(self) -> Path:
        return self.checkpoints.save(self.iteration, self.state(), self.replay)

    def _resume_point(self, cfg: TrainConfig) -> tuple[Path, dict] | None:
        """(newest good checkpoint, its state), after checking that ``cfg`` may continue it."""
        path = CheckpointManager(self.run_dir).latest()
        if path is None:
            return None
        state = CheckpointManager.load_state(path, trust=self.trust_checkpoint)
        # the saved config with this version's defaults for fields it predates (they change nothing)
        differences = config_differences(config_from_dict(state["config"]).to_dict(), cfg.to_dict())
        if differences:
            raise ValueError(
                f"cannot resume {path} with a different config: {'; '.join(differences)}. "
                f"On resume only these may change: {', '.join(RESUME_OVERRIDABLE)}"
            )
        if cfg.iterations < state["iteration"]:
            raise ValueError(
                f"iterations={cfg.iterations} is below the checkpoint's iteration {state['iteration']} "
                f"({path}): give iterations >= {state['iteration']}"
            )
        return path, state

    def _restore(self, path: Path, state: dict) -> None:
        self.qnet.load_state_dict(state["qnet"])
        self.loss.load_state_dict(state["loss"])
        self.policy.load_state_dict(state["policy"])
        self.optimizer.load_state_dict(state["optimizer"])
        CheckpointManager.load_replay(path, self.replay, trust=self.trust_checkpoint)
        self.iteration, self.episodes = state["iteration"], state["episodes"]
        self.previous_primitive = state["previous_primitive"]
        self.hindsight.load(state.get("hindsight_scenes", []))  # absent from checkpoints that predate it
        self.place_hindsight.load(state.get("hindsight_lifted_from"))
        w = state["windows"]
        self.tally.load(w)
        self.episode_outcomes.extend(w["episode_outcomes"])
        rng = state["rng"]
        torch.set_rng_state(rng["torch"].cpu())
        np.random.set_state(rng["numpy"])
        random.setstate(rng["python"])
        if rng["cuda"] is not None and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(rng["cuda"])
        if self.env is not None and state["env"] is not None:
            self.td = self.env.restore_episode(state["env"])
        elif self.env is not None:  # a multi-worker run's episodes are not saved: go on with new scenarios
            self.env.set_seed(worker_seeds(self.seed_base, 1, self.episodes)[0])
        self.qnet.reset_goal_cache()
        print(f"resumed from {path} at iteration {self.iteration}")

    # ---------------------------------------------------------------- one iteration
    def act(self, td) -> TensorDict:
        self.qnet.eval()
        with torch.no_grad():
            out = self.policy(td.clone().to(self.device))
        td["action"] = out["action"].cpu()
        return out

    def learn(self, transition: TensorDict, primitive: int) -> dict:
        """One gradient step on the new transition plus prioritized replays; then store it, and
        its hindsight copies (``replay.hindsight_grasps``; ``primitive`` is the transition's)."""
        stored = compress(transition, with_next_observation=self.cfg.loss.gamma > 0)
        # the newest transition is learned from as it comes (weight 1, the largest of TorchRL's
        # max-normalised importance weights); replays carry their importance weights (replay.beta)
        newest = stored.unsqueeze(0).clone(False)
        newest[PRIORITY_WEIGHT] = torch.ones(1)
        batch_parts = [newest]
        sampled = None
        if len(self.replay) > 0 and self.cfg.replay.batch_size > 1:
            sampled = self.replay.sample(min(self.cfg.replay.batch_size - 1, len(self.replay)))
            batch_parts.append(sampled.select(*newest.keys(include_nested=True, leaves_only=True)))
        batch = torch.cat(batch_parts, 0)
        batch = decompress(batch).to(self.device)
        self.qnet.train()
        losses = self.loss(batch)
        self.optimizer.zero_grad(set_to_none=True)
        losses["loss"].backward()
        self.optimizer.step()
        if self.target_updater is not None:
            self.target_updater.step()
        td_error = batch["td_error"].detach().cpu()
        # hindsight copies (none unless replay.hindsight_grasps or replay.hindsight_places, which need
        # this process's env) are stored, not learned from now: they wait for the replay at its highest priority
        threshold = self.env.completion_threshold if self.env is not None else None
        copies = self.hindsight.relabelled(transition, primitive, stored, threshold, self.iteration)
        for copy in copies + self.place_hindsight.relabelled(transition, primitive, stored):
            copy["td_error"] = torch.tensor(float(self.replay.sampler.default_priority))
            self.replay.add(copy)
        stored["td_error"] = td_error[0]
        self.replay.add(stored)
        if sampled is not None:
            sampled["td_error"] = td_error[1:]
            self.replay.update_tensordict_priority(sampled)
        return {k: float(v.detach()) for k, v in losses.items() if k.startswith("loss")}

    def absorb(self, transition: TensorDict, previous_primitive: int | None) -> tuple[dict, int]:
        """Everything one transition does to the learner, whoever collected it: one gradient step
        (``learn``), one step of epsilon's schedule, the success windows and the episode counts.
        ``previous_primitive``: the primitive before it in the same episode (None at its start), for
        the GRASP-after-PUSH window. Returns the losses and this transition's primitive."""
        nxt = transition["next"]
        primitive = int(decode_action(int(transition["action"]), *self.actor.action_dims).primitive)
        losses = self.learn(transition, primitive)
        self.policy[-1].step()  # anneal epsilon
        self.tally.add(primitive, bool(nxt["grasp_success"]), bool(nxt["push_success"]), previous_primitive)
        self.iteration += 1
        if bool(nxt["done"]):
            self.episodes += 1
            self.episode_outcomes.append((bool(nxt["completed"]), int(nxt["step_count"])))
        return losses, primitive

    def scalars(self, losses: dict, reward: float, rate: float) -> dict:
        def mean(values):
            return float(np.mean(values)) if len(values) else None

        outcomes = list(self.episode_outcomes)
        return dict(
            **losses,
            reward=reward,
            epsilon=float(self.policy[-1].eps),
            **self.tally.rates(),
            completion_rate=mean([c for c, _ in outcomes]),
            episode_steps=mean([s for c, s in outcomes if c]),
            episodes=self.episodes,
            iterations_per_s=rate,
            replay_size=len(self.replay),
            rss_mb=psutil.Process().memory_info().rss / 2**20,
        )  # a leak shows once the replay is full

    def q_map_image(self, td) -> np.ndarray:
        from rearrange.visualization import q_maps_panel

        self.qnet.eval()
        with torch.no_grad():
            q = self.qnet(td.clone().to(self.device))["action_value"].cpu()
        return q_maps_panel(td, q)

    # ---------------------------------------------------------------- the loop
    def run(self, stop_after: int | None = None) -> Path:
        """Train until ``cfg.iterations`` (or ``stop_after``) iterations, checkpointing on the way."""
        from tqdm import tqdm

        cfg = self.cfg
        target = cfg.iterations if stop_after is None else min(cfg.iterations, stop_after)
        loop = self._iterations_here if cfg.collection.workers == 1 else self._iterations_from_workers
        self._start, self._start_iteration = time.perf_counter(), self.iteration
        with tqdm(total=target, initial=self.iteration, desc=f"train {cfg.name}", unit="it", dynamic_ncols=True) as bar:
            for losses, reward in loop(target):
                self._report(losses, reward, target, bar)
        self.logger.close()
        return self.run_dir

    def _iterations_here(self, target: int):
        """One worker, in this process: act, step, learn; yields (losses, reward) per iteration with
        ``self.td`` the observation to continue from (what a checkpoint saves). The steps come from
        ``rearrange.envs.play``, the loop every episode of the library is played with, which resets
        the env at an episode's end (``continuing=True``) before the step is learned from."""
        steps = play(self.env, self._act_and_time, td=self.td, observer=self, continuing=True)
        while self.iteration < target:
            clock, deciding = time.perf_counter(), self.seconds["decision"]
            transition, self.td = next(steps)
            # the step's time apart from its decision: the primitive, and a reset at an episode's end
            self.seconds["env"] += time.perf_counter() - clock - (self.seconds["decision"] - deciding)
            clock = time.perf_counter()
            losses, primitive = self.absorb(transition, self.previous_primitive)
            self._lap("learn", clock)
            nxt = transition["next"]
            self.previous_primitive = None if bool(nxt["done"]) else primitive
            yield losses, float(nxt["reward"])

    def _act_and_time(self, td) -> TensorDict:
        """``play``'s policy: ``act`` (which writes the action into ``td``), timed as the decision."""
        clock = time.perf_counter()
        self.act(td)
        self._lap("decision", clock)
        return td

    def on_reset(self, td) -> None:
        """``play``'s hook at every new episode: the cached goal features belong to the last one."""
        self.qnet.reset_goal_cache()

    def _iterations_from_workers(self, target: int):
        """``collection.workers`` simulators in a TorchRL collector: yields (losses, reward) per
        collected transition, with ``self.td`` its next observation (for the Q-map images)."""
        c = self.cfg.collection
        if self.iteration >= target:
            return
        configs = [self.cfg.env_config(seed) for seed in worker_seeds(self.seed_base, c.workers, self.episodes)]
        self.qnet.eval()  # the workers' copies act; only the learner trains
        collection = ParallelCollection(self.policy, configs, target - self.iteration, c.backend, c.ray_address)
        previous: dict[int, int] = {}  # the last primitive of each episode in flight, by trajectory id
        try:
            clock = time.perf_counter()
            for i, (stream, transition) in enumerate(collection):
                if i == 0:  # the workers' start (imports, simulators), not a cost of each transition
                    self.startup_seconds += time.perf_counter() - clock
                    clock = time.perf_counter()
                else:  # waiting for the workers: their simulation and decisions
                    clock = self._lap("env", clock)
                losses, primitive = self.absorb(transition, previous.pop(stream, None))
                nxt = transition["next"]
                if not bool(nxt["done"]):
                    previous[stream] = primitive
                self.td = nxt
                if self.iteration % c.sync_every == 0:
                    collection.sync_weights()
                clock = self._lap("learn", clock)
                yield losses, float(nxt["reward"])
                clock = time.perf_counter()
                if self.iteration >= target:
                    break
        finally:
            collection.close()

    def _report(self, losses: dict, reward: float, target: int, bar) -> None:
        """Metrics, Q-map images, checkpoints and the progress bar after one iteration."""
        cfg = self.cfg
        rate = (self.iteration - self._start_iteration) / (time.perf_counter() - self._start)
        if self.iteration % cfg.logging.log_every == 0 or self.iteration == target:
            self.logger.log_scalars(self.iteration, self.scalars(losses, reward, rate))
        if self.iteration % cfg.logging.image_every == 0:
            self.logger.log_image(self.iteration, "q_maps", self.q_map_image(self.td))
        if self.iteration % cfg.checkpoint_every == 0 or self.iteration == cfg.iterations:
            self.save()
        bar.set_postfix(
            loss=f"{losses['loss']:.3f}",
            grasp=self.scalars(losses, 0, rate)["grasp_success_rate"],
            eps=f"{float(self.policy[-1].eps):.2f}",
        )
        bar.update(1)

    def _lap(self, part: str, since: float) -> float:
        now = time.perf_counter()
        self.seconds[part] += now - since
        return now

    def close(self):
        if self.env is not None:
            self.env.close()
