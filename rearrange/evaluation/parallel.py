"""Play many episodes, in this process or in several simulator processes, with the same records.

An evaluation is a list of ``EpisodeJob``s: which env (its ``RearrangeEnv`` keyword arguments),
which scenario seed, and the group (the protocol setting) it belongs to. ``play_jobs`` plays them
with one policy (a ``PolicySpec``, which each process opens for itself) and returns one
``EpisodeRecord`` per job, in job order. An episode depends on its seed alone (the env rebuilds the
scene at every reset; the policies reset their per-episode state), so ``workers=N`` returns exactly
the records of ``workers=1`` (wall times aside), in whatever order the workers finish.

With ``workers > 1`` each worker keeps one env per env setting and plays one job at a time: a
process of this machine forked from a fork server that imported the simulator once
(``backend="process"``, ``worker_context``), or a Ray actor anywhere on a Ray cluster
(``backend="ray"``, ``pip install -e ".[ray]"``; ``ray_address`` None starts a local one), so that
one command evaluates on many machines. A worker that dies (killed, out of memory, a crash in the simulator) is
replaced, and its job is played again on another worker; a job whose worker died ``max_attempts``
times is recorded as failed, with terminated reason and failure cause ``worker_died``.
An exception inside an episode is a bug, not a death: it stops the evaluation with the worker's
traceback.

``EpisodeJournal`` is the append-only file (one JSON line per finished episode) from which an
interrupted evaluation continues (``rearrange eval --protocol ... --resume``).
"""

from __future__ import annotations

import importlib
import json
import multiprocessing as mp
import os
import traceback
from dataclasses import dataclass, replace
from multiprocessing.connection import wait
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from rearrange.policies.spec import OpenPolicy, PolicySpec

if TYPE_CHECKING:
    from .episodes import EpisodeRecord

BACKENDS = ("process", "ray")
# What every worker needs, imported once by multiprocessing's fork server, from which each worker is
# forked: a worker then starts in a fraction of a second instead of importing torch, TorchRL and the
# simulator for about 10 s. The server never renders and never runs torch, so it holds nothing that
# is unsafe to fork (a SAPIEN renderer, a torch thread pool); where there is no fork server (not
# Linux or macOS), workers are spawned.
WORKER_PRELOAD = (
    "rearrange.evaluation.episodes",
    "rearrange.policies.oracle",
    "rearrange.policies.checkpoint",
    "rearrange.evaluation.fork_ready",  # last: freezes what the others imported
)


def worker_context():
    """The multiprocessing context the workers start from: the fork server preloading
    ``WORKER_PRELOAD``, or spawn."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(list(WORKER_PRELOAD))
    return ctx


def start_worker_server() -> None:
    """Start the workers' fork server now, so that its imports run beside this process's own (call it
    before importing the simulator); ``play_jobs`` starts it anyway when it is not running."""
    if worker_context().get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


@dataclass(frozen=True)
class EpisodeJob:
    group: str  # the setting it belongs to, e.g. 'general-4'
    env_kwargs: tuple  # RearrangeEnv keyword arguments as sorted (name, value) pairs: hashable, picklable
    seed: int  # the scenario seed
    video_path: str | None = None  # where a failed episode's video goes (None: no video)

    @staticmethod
    def of(group: str, env_kwargs: dict, seed: int, video_path=None) -> "EpisodeJob":
        return EpisodeJob(
            group, tuple(sorted(env_kwargs.items())), int(seed), None if video_path is None else str(video_path)
        )

    @property
    def key(self) -> tuple[str, int]:
        return self.group, self.seed


def resolve_workers(workers: int | str) -> int:
    """``workers`` as a count: an integer >= 1, or 'auto' (the number of cores this process may use)."""
    if workers == "auto":
        return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)
    try:
        n = int(workers)
    except (TypeError, ValueError):
        n = 0
    if n < 1 or str(n) != str(workers).strip():
        raise ValueError(f"workers={workers!r} must be an integer >= 1 or 'auto'")
    return n


def died_record(job: EpisodeJob, attempts: int) -> EpisodeRecord:
    """The record of an episode that could not be played: its worker died ``attempts`` times."""
    from rearrange.envs.config import EnvConfig

    from .episodes import EpisodeRecord

    kwargs = dict(job.env_kwargs)
    config = EnvConfig(**kwargs)
    scenario = config.episode_scenario(job.seed)
    return EpisodeRecord(
        scenario=scenario.kind,
        scene=scenario.name,
        scenario_seed=job.seed,
        num_objects=config.objects_in_episode(job.seed),
        completed=False,
        terminated_reason="worker_died",
        primitives=0,
        steps=0,
        pushes=0,
        grasps=0,
        grasp_successes=0,
        grasps_after_push=0,
        grasp_successes_after_push=0,
        placed_regrasps=0,
        unreached_motions=0,
        completion_threshold=config.episode_completion_threshold(job.seed),
        final_max_goal_error=None,  # never measured
        final_mean_goal_error=None,
        total_reward=0.0,
        wall_time_s=0.0,
        failure_cause="worker_died",
        robot=config.robot,
        diagnostics={"attempts": attempts},
    )


def record_of(payload: dict) -> EpisodeRecord:
    """The ``EpisodeRecord`` of a worker's or a journal's ``to_dict()``."""
    from .episodes import EpisodeRecord

    return EpisodeRecord(**payload)


class _Player:
    """Plays jobs in one process: one env per env setting (the last one kept open), the policy
    opened once. ``policy``: a ``PolicySpec``, an ``OpenPolicy``, or a callable ``make_policy(env)``."""

    def __init__(self, policy):
        if isinstance(policy, PolicySpec):
            policy = policy.open()
        elif not isinstance(policy, OpenPolicy):
            if not callable(policy):
                raise ValueError(f"policy={policy!r} must be a PolicySpec or a callable make_policy(env)")
            policy = OpenPolicy("in-process policy", {}, "in-process policy", policy)
        self.policy_source = policy
        self.env_kwargs, self.env, self.policy = None, None, None

    def play(self, job: EpisodeJob) -> EpisodeRecord:
        from .episodes import play_seed

        if job.env_kwargs != self.env_kwargs:
            from rearrange.envs import RearrangeEnv

            self.close()
            self.env = RearrangeEnv(**dict(job.env_kwargs))
            self.policy = self.policy_source.for_env(self.env)
            self.env_kwargs = job.env_kwargs
        record = play_seed(self.env, self.policy, job.seed, video_path=job.video_path)
        record.trained_on = self.policy_source.trained_robot
        return record

    def close(self):
        if self.env is not None:
            self.env.close()
        self.env_kwargs, self.env, self.policy = None, None, None


def _worker_main(conn, spec: PolicySpec, num_threads: int):
    from rearrange.envs.torchrl_env import set_worker_threads

    set_worker_threads(num_threads)
    player = _Player(spec)
    try:
        while True:
            job = conn.recv()
            if job is None:
                break
            try:
                conn.send(("record", player.play(job).to_dict()))
            except Exception:  # a bug: report it, the main process stops the evaluation
                conn.send(("error", traceback.format_exc()))
    finally:
        player.close()


class _ProcessWorkers:
    """Transport of ``_dispatch``: processes of this machine (``worker_context``), one Pipe each."""

    label = "a worker"

    def __init__(self, spec: PolicySpec, workers: int, ray_address=None):
        self.ctx = worker_context()
        self.spec, self.threads = spec, max(1, (os.cpu_count() or 1) // workers)
        self.running = []  # (process, conn)

    def start(self):
        conn, child = self.ctx.Pipe()
        process = self.ctx.Process(target=_worker_main, args=(child, self.spec, self.threads), daemon=True)
        process.start()
        child.close()
        worker = (process, conn)
        self.running.append(worker)
        return worker

    def pid(self, worker) -> int:
        return worker[0].pid

    def send(self, worker, job: EpisodeJob):
        worker[1].send(job)

    def next_result(self, busy: list):
        """(worker, ('record', dict) | ('error', text) | None): the first busy worker that answered
        or died (None)."""
        ready = set(wait([c for _, c in busy] + [p.sentinel for p, _ in busy]))
        for process, conn in busy:
            if conn in ready or process.sentinel in ready:
                try:
                    return (process, conn), (conn.recv() if conn.poll() else None)
                except (EOFError, OSError):
                    return (process, conn), None

    def discard(self, worker):
        worker[0].join()
        self.running.remove(worker)

    def retire(self, worker):
        """Tell an idle worker to stop (it is joined by ``close``)."""
        try:
            worker[1].send(None)
        except (BrokenPipeError, OSError):
            pass

    def close(self):
        for worker in self.running:  # all stop at once, then each is joined
            self.retire(worker)
        for process, _ in self.running:
            process.join(timeout=10)
            if process.is_alive():
                process.kill()
                process.join()


def play_jobs(
    jobs: list[EpisodeJob],
    policy,
    workers: int = 1,
    video_failures: int = 0,
    progress: str | None = None,
    on_record: Callable[[EpisodeJob, EpisodeRecord], None] | None = None,
    max_attempts: int = 2,
    on_dispatch: Callable[[EpisodeJob, int], None] | None = None,
    backend: str = "process",
    ray_address: str | None = None,
) -> list[EpisodeRecord]:
    """Play every job on ``workers`` simulator processes (1: in this process) and return the records
    in job order. ``backend``: 'process' (processes of this machine) or 'ray' (Ray actors on the
    cluster at ``ray_address``; None: a local one, started for this call).

    ``policy`` is a ``PolicySpec`` (which each worker opens), or for ``workers=1`` also a callable
    ``make_policy(env)``. The first ``video_failures`` failed jobs of each group (in job order) that
    have a ``video_path`` get their video written there. ``on_record(job, record)`` is called as
    each episode finishes (in completion order); ``on_dispatch(job, pid)`` as a job is sent to a
    worker process. ``progress`` labels a progress bar (None: none)."""
    from tqdm import tqdm

    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r} is unknown: allowed {', '.join(BACKENDS)}")
    if workers > 1 and len(jobs) > 1 and not isinstance(policy, PolicySpec):
        raise ValueError(f"workers={workers} needs a PolicySpec (which each process opens), not {policy!r}")
    if not video_failures:
        jobs = [replace(job, video_path=None) for job in jobs]
    records: list[EpisodeRecord | None] = [None] * len(jobs)
    with tqdm(total=len(jobs), desc=progress, unit="ep", disable=progress is None) as bar:

        def finished(i: int, record: EpisodeRecord):
            records[i] = record
            if on_record is not None:
                on_record(jobs[i], record)
            done = [r for r in records if r is not None]
            bar.set_postfix(completed=f"{sum(r.completed for r in done)}/{len(done)}")
            bar.update(1)

        if workers <= 1 or len(jobs) <= 1:
            player, failures = _Player(policy), {}
            try:
                for i, job in enumerate(jobs):
                    if failures.get(job.group, 0) >= video_failures:
                        job = replace(job, video_path=None)
                    finished(i, player.play(job))
                    failures[job.group] = failures.get(job.group, 0) + (not records[i].completed)
            finally:
                player.close()
        else:  # every failed job writes its video; those beyond the first video_failures are removed
            n = min(workers, len(jobs))
            transport = (_RayActors if backend == "ray" else _ProcessWorkers)(policy, n, ray_address)
            # the records' module imports the simulator: import it now, beside the fork server's own
            # imports, not at the first record, while every worker would wait for its next job
            importlib.import_module(".episodes", __package__)
            _dispatch(transport, jobs, n, finished, max_attempts, on_dispatch)
            failures = {}
            for job, record in zip(jobs, records):
                if job.video_path is not None and not record.completed:
                    failures[job.group] = failures.get(job.group, 0) + 1
                    if failures[job.group] > video_failures:
                        Path(job.video_path).unlink(missing_ok=True)
    return records


def _dispatch(transport, jobs, workers, finished, max_attempts, on_dispatch):
    """Keep ``workers`` workers of ``transport`` busy with one job each until every job has a
    record; a worker that dies is replaced and its job played again (``max_attempts`` in all)."""
    pending = list(range(len(jobs)))[::-1]  # a stack: pop() gives job order
    attempts = [0] * len(jobs)
    job_of = {}  # busy worker -> job index

    def dispatch(worker):
        if not pending:  # nothing left for it: it shuts down while the others finish
            transport.retire(worker)
        else:
            i = pending.pop()
            attempts[i] += 1
            job_of[worker] = i
            transport.send(worker, jobs[i])
            if on_dispatch is not None:
                on_dispatch(jobs[i], transport.pid(worker))

    try:
        for _ in range(workers):
            dispatch(transport.start())
        while job_of:
            worker, message = transport.next_result(list(job_of))
            i = job_of.pop(worker)
            if message is None:  # the worker died mid-episode: replace it, play its job again
                transport.discard(worker)
                if attempts[i] >= max_attempts:
                    finished(i, died_record(jobs[i], attempts[i]))
                else:
                    pending.append(i)
                if pending:
                    dispatch(transport.start())
                continue
            kind, payload = message
            if kind == "error":
                raise RuntimeError(
                    f"episode {jobs[i].group} seed {jobs[i].seed} failed in {transport.label}:\n{payload}"
                )
            dispatch(worker)  # first, so that the worker plays on while this process files the record
            finished(i, record_of(payload))
    finally:
        transport.close()


class _RayPlayer:
    """A Ray actor's body: a ``_Player`` in the actor's process."""

    def __init__(self, spec: PolicySpec, num_threads: int):
        from rearrange.envs.torchrl_env import set_worker_threads

        set_worker_threads(num_threads)
        self.player = _Player(spec)

    def pid(self) -> int:
        return os.getpid()

    def play(self, job: EpisodeJob) -> dict:
        return self.player.play(job).to_dict()


class _RayActors:
    """Transport of ``_dispatch``: Ray actors (one CPU each) on the cluster at ``ray_address``
    (None: a local one, started here and shut down by ``close``)."""

    label = "a Ray actor"

    def __init__(self, spec: PolicySpec, workers: int, ray_address=None):
        try:
            import ray
        except ImportError:
            raise ValueError('backend="ray" needs Ray: pip install -e ".[ray]"') from None
        self.ray, self.started = ray, not ray.is_initialized()
        if self.started:
            ray.init(address=ray_address, include_dashboard=False, log_to_driver=False)
        self.actor_class = ray.remote(num_cpus=1, max_restarts=0)(_RayPlayer)
        self.spec, self.running, self.in_flight = spec, {}, {}  # actor -> pid; ObjectRef -> actor

    def start(self):
        actor = self.actor_class.remote(self.spec, 1)  # one thread: one core per actor
        self.running[actor] = self.ray.get(actor.pid.remote())
        return actor

    def pid(self, actor) -> int:
        return self.running[actor]

    def send(self, actor, job: EpisodeJob):
        self.in_flight[actor.play.remote(job)] = actor

    def next_result(self, busy: list):
        (ref,), _ = self.ray.wait(list(self.in_flight), num_returns=1)
        actor = self.in_flight.pop(ref)
        try:
            return actor, ("record", self.ray.get(ref))
        except self.ray.exceptions.RayActorError:
            return actor, None
        except self.ray.exceptions.RayTaskError as err:
            return actor, ("error", str(err))

    def discard(self, actor):
        self.running.pop(actor)

    def retire(self, actor):
        self.ray.kill(actor)
        self.running.pop(actor)

    def close(self):
        for actor in self.running:
            self.ray.kill(actor)
        if self.started:
            self.ray.shutdown()


class EpisodeJournal:
    """One JSON line per finished episode, after a header line that says what is being evaluated.

    ``EpisodeJournal(path, header, resume=True)`` reads the records of an earlier, interrupted run
    of the same evaluation (``done``: {(group, seed): record}); a header that differs (another
    policy, seeds or settings) is an error naming the difference, and the file is left as it was.
    Without ``resume`` the file starts afresh. A last line cut off by a kill is dropped."""

    def __init__(self, path: str | Path, header: dict, resume: bool = False):
        self.path = Path(path)
        header = json.loads(json.dumps(header))  # the JSON form, as it is read back
        self.done: dict[tuple[str, int], EpisodeRecord] = {}
        if resume and self.path.is_file():
            lines = self.path.read_text().splitlines()
            try:
                saved = json.loads(lines[0]) if lines else None
            except json.JSONDecodeError:
                saved = None
            if not isinstance(saved, dict) or "header" not in saved:
                raise ValueError(f"{self.path} is not an episode journal of `rearrange eval` (no header line)")
            saved = saved["header"]
            differences = [
                f"{k}: {saved.get(k)!r} there, {header.get(k)!r} now"
                for k in sorted(set(saved) | set(header))
                if saved.get(k) != header.get(k)
            ]
            if differences:
                raise ValueError(
                    f"--resume: {self.path} records another evaluation ({'; '.join(differences)}); "
                    f"resume with the same arguments, or use another --out-dir"
                )
            for line in lines[1:]:
                try:
                    entry = json.loads(line)
                except json.JSONDecodeError:
                    break  # cut off by a kill: that episode is played again
                self.done[(entry["group"], int(entry["seed"]))] = record_of(entry["record"])
            self._rewrite(header)  # drops a cut-off line
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._rewrite(header)

    def _rewrite(self, header: dict):
        lines = [json.dumps({"header": header})]
        lines += [json.dumps({"group": g, "seed": s, "record": r.to_dict()}) for (g, s), r in self.done.items()]
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text("\n".join(lines) + "\n")
        tmp.replace(self.path)

    def append(self, job: EpisodeJob, record: EpisodeRecord):
        self.done[job.key] = record
        with self.path.open("a") as f:
            f.write(json.dumps({"group": job.group, "seed": job.seed, "record": record.to_dict()}) + "\n")
            f.flush()
            os.fsync(f.fileno())
