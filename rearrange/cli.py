"""Command line: ``rearrange demo | eval | train | export | sweep | config | scene | bench``.

Bad input (an unknown or out-of-range value, a malformed or missing file, a checkpoint that cannot be
used) ends with exit status 2 and one line naming the value and what is allowed, before anything
is written.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import json
import sys
from pathlib import Path


def _int_in(minimum: int, maximum: int | None = None):
    """argparse type: an integer in [minimum, maximum]; anything else is a usage error (exit 2)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < minimum or (maximum is not None and value > maximum):
            allowed = f"in [{minimum}, {maximum}]" if maximum is not None else f">= {minimum}"
            raise argparse.ArgumentTypeError(f"{value} is out of range: allowed {allowed}")
        return value

    parse.__name__ = "integer"
    return parse


def _add_env_arguments(p: argparse.ArgumentParser):
    from rearrange.envs.config import EnvConfig  # its field defaults are the defaults here: one place
    from rearrange.envs.objects import SHAPE_SETS
    from rearrange.envs.robots import ROBOTS
    from rearrange.envs.scenarios import FIXED_OBJECT_COUNTS, MAX_OBJECTS, SCENARIO_KINDS

    fixed = ", ".join(f"{kind} has {n}" for kind, n in FIXED_OBJECT_COUNTS.items())
    p.add_argument(
        "--robot",
        default=None,  # _robot: the trained policy's own robot, else EnvConfig's
        choices=sorted(ROBOTS),
        help=f"the robot to play with (default: the one a trained policy learned with, else {EnvConfig.robot})",
    )
    p.add_argument("--scenario", default=EnvConfig.scenario, choices=SCENARIO_KINDS)
    p.add_argument(
        "--num-objects",
        type=_int_in(1, MAX_OBJECTS),
        default=None,  # _env_kwargs: the scenario's fixed count, else EnvConfig's
        help=f"objects per scene (default {EnvConfig.num_objects}; {fixed})",
    )
    p.add_argument(
        "--shapes",
        default=EnvConfig.shapes,
        choices=sorted(SHAPE_SETS),
        help="shape families: 'train', the novel 'test' families (reported results), the 'dev' families "
        "(choosing levers), or 'all'",
    )
    p.add_argument(
        "--appearance",
        type=_appearance,
        default=EnvConfig.appearance,
        help="the objects' colours: 'random' (their own; a scene file's), 'one' (grey), 'one:R,G,B', "
        "'one:random', 'palette:tab10' (held out from training), 'lookalike' or 'mixed' (docs/scenes.md#appearance)",
    )
    p.add_argument("--seed", type=_int_in(0), default=EnvConfig.seed, help="scenario seed of the first episode")
    p.add_argument(
        "--max-steps",
        type=_int_in(1),
        default=EnvConfig.max_steps,
        help="primitives before truncation (default 6 per object)",
    )


def _appearance(text: str) -> str:
    from rearrange.envs.appearance import parse_appearance

    try:
        parse_appearance(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return text


def _env_kwargs(args) -> dict:
    from rearrange.envs.config import EnvConfig
    from rearrange.envs.scene_files import scene_paths

    n = args.num_objects
    if n is None:
        n = EnvConfig.default_object_count(args.scenario)
    kwargs = dict(
        robot=args.robot or EnvConfig.robot,
        scenario=args.scenario,
        num_objects=n,
        shapes=args.shapes,
        seed=args.seed,
        max_steps=args.max_steps,
        appearance=args.appearance,
    )
    scenes = getattr(args, "scenes", None) or ([args.scene] if getattr(args, "scene", None) else None)
    if scenes:
        kwargs["scenes"] = tuple(str(p) for p in scene_paths(scenes))
    return kwargs


def cmd_demo(args) -> int:
    from rearrange.envs import RearrangeEnv
    from rearrange.evaluation import run_episode
    from rearrange.policies.shipped import card_summary
    from rearrange.visualization import EpisodeVideo

    if args.strip and Path(args.strip).suffix.lower() != ".png":
        raise ValueError(f"--strip {args.strip!r} must end in .png")
    _, opened = _open_policy(args)
    kwargs = _played_env(args, opened)
    _print_header("demo", opened, kwargs)
    env = RearrangeEnv(**kwargs)
    video = EpisodeVideo(env, motion_every=None if args.no_motion else 8)
    policy = opened.for_env(env)
    print(f"up to {env.config.step_limit} primitives")
    record = run_episode(env, policy, observer=video)
    outcome = _outcome_text(record)
    caption = f"{opened.label}: {outcome} after {record.primitives} primitives (seed {args.seed})"
    if opened.card is not None:  # one episode is not the policy's rate: the card's protocol result is
        caption += f" | {card_summary(opened.card)}"
    path = video.write(args.out, caption, fps=args.fps)
    if args.strip:
        print(f"wrote {video.write_strip(args.strip)} (frames of the episode)")
    env.close()
    print(f"{outcome} in {record.primitives} primitives; wrote {path} ({len(video.demo.frames)} frames)")
    return 0


def _robot(args, opened) -> str:
    """The robot to play with: ``--robot`` if given, else the trained policy's own, else EnvConfig's."""
    from rearrange.envs.config import EnvConfig

    return args.robot or opened.trained_robot or EnvConfig.robot


def _played_env(args, opened) -> dict:
    """The env settings an episode plays with: the command's, then the settings the network was
    built for (a trained policy's ``env_overrides``), and the robot of ``_robot``. A value the policy
    overrides other than those the network is built for is printed with both values."""
    from rearrange.envs.config import EnvConfig
    from rearrange.policies.checkpoint import NETWORK_ENV_FIELDS

    kwargs = _env_kwargs(args)
    for name, value in opened.env_overrides.items():
        default = getattr(EnvConfig, name)
        if name not in NETWORK_ENV_FIELDS and value != default:
            print(f"{name}: {value!r} (the trained policy's run; the env's default is {default!r})")
    return {**kwargs, **opened.env_overrides, "robot": _robot(args, opened)}


def _robot_text(opened, robot: str) -> str:
    """'panda' for a scripted policy; 'trained on panda, evaluated on ur5' for a trained one."""
    return robot if opened.trained_robot is None else f"trained on {opened.trained_robot}, evaluated on {robot}"


def _print_header(what: str, opened, kwargs: dict, episodes: int | None = None, protocol: str | None = None):
    """What an evaluation or demo plays, before it starts: a plain ``eval`` of a trained policy plays
    the training shapes unless ``--shapes`` says otherwise, where the protocol plays the novel ones."""
    from rearrange.envs.objects import SHAPE_SETS

    shapes = kwargs.get("shapes")
    shape_text = {
        "train": "training shapes",
        "test": "novel test shapes",
        "dev": "development shapes",
        "all": "all shapes",
    }.get(shapes, shapes)
    if "scenes" in kwargs:
        setting = f"{len(kwargs['scenes'])} scene files"
    elif protocol:
        setting = f"protocol {protocol}, {shape_text} ({', '.join(SHAPE_SETS.get(shapes, (shapes,)))})"
    else:
        setting = f"{kwargs['scenario']}-{kwargs['num_objects']}, {shape_text} ({', '.join(SHAPE_SETS.get(shapes, (shapes,)))})"
    count = "" if episodes is None else f", {episodes} episodes{' per setting' if protocol else ''}"
    appearance = kwargs.get("appearance", "random")
    setting += "" if appearance == "random" else f" | appearance {appearance}"
    print(
        f"{what}: {opened.label} | robot: {_robot_text(opened, kwargs['robot'])} | {setting} | "
        f"{'seed base' if episodes is not None else 'scenario seed'} {kwargs['seed']}{count}"
    )


def _outcome_text(record) -> str:
    text = {"completed": "completed", "out_of_workspace": "object out of workspace", "step_limit": "step limit"}[
        record.terminated_reason
    ]
    return text if record.failure_cause is None else f"{text} (failure cause: {record.failure_cause})"


def _open_policy(args):
    """(the PolicySpec of --checkpoint, --policy-file or --policy; that policy, opened)."""
    from rearrange.policies.spec import PolicySpec

    spec = PolicySpec(
        name=args.policy,
        checkpoint=args.checkpoint,
        policy_file=args.policy_file,
        device=args.device,
        trust_checkpoint=args.trust_checkpoint,
        seed=args.seed,
        decision_overrides=tuple(args.decision),
    )
    opened = spec.open()
    if spec.trained:
        print(f"policy: {opened.identity}")
    return spec, opened


def _add_policy_arguments(p: argparse.ArgumentParser):
    from rearrange.policies.spec import POLICY_NAMES

    p.add_argument("--policy", default="oracle", choices=POLICY_NAMES)
    p.add_argument("--checkpoint", default=None, metavar="RUN_DIR", help="a training run's newest checkpoint")
    p.add_argument("--policy-file", default=None, metavar="FILE", help="a policy file of `rearrange export`")
    p.add_argument("--device", default="auto", help="for --checkpoint / --policy-file: cpu, cuda or auto")
    p.add_argument(
        "--trust-checkpoint",
        action="store_true",
        help="read a checkpoint of an earlier version (format 1, pickled): only for runs you made",
    )
    p.add_argument(
        "--decision",
        action="append",
        default=[],
        type=_decision_item,
        metavar="KEY=VALUE",
        help="a trained policy plays with another value of one of its run's decision keys, the config values "
        "no weight depends on (rearrange.policies.checkpoint.DECISION_KEYS), e.g. model.eq4.template=lifted, "
        "policy.skips.tried_radius=null (off), env.tried_put_backs=true or policy.skips.goal_match_threshold=0.9; repeatable",
    )


def _decision_item(text: str) -> tuple:
    """``"model.eq4.pixel_stride=2"`` -> ("model.eq4.pixel_stride", 2): the value read as YAML, as
    a config override's is (the config checks it)."""
    import yaml

    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"{text!r} must look like section.key=value")
    try:
        return key.strip(), yaml.safe_load(raw)
    except yaml.YAMLError:
        raise argparse.ArgumentTypeError(f"{text!r}: the value {raw!r} is not valid YAML") from None


def cmd_export(args) -> int:
    from rearrange.policies import TrainedPolicy

    trained = TrainedPolicy(
        args.run_dir, device="cpu", checkpoint=args.checkpoint, trust_checkpoint=args.trust_checkpoint
    )
    path = trained.export(args.out)
    print(
        f"wrote {path} ({path.stat().st_size / 2**20:.1f} MB): the network of {trained.checkpoint} "
        f"(iteration {trained.iteration}) and its config"
    )
    return 0


def cmd_eval(args) -> int:
    from rearrange.evaluation.parallel import EpisodeJob, play_jobs, resolve_workers, start_worker_server

    if args.video_failures and not (args.out or args.protocol):
        raise ValueError(
            "--video-failures writes its videos beside --out (or into --out-dir with --protocol): give --out"
        )
    if args.resume and not args.protocol:
        raise ValueError("--resume continues an interrupted --protocol evaluation: give --protocol")
    if args.scenes and args.protocol:
        raise ValueError("--scenes plays the given scene files, --protocol the paper's generated settings: give one")
    workers = resolve_workers(args.workers)
    if workers > 1 and args.backend == "process":
        start_worker_server()  # the workers' imports run beside this process's own
    from rearrange.evaluation import summarize

    spec, opened = _open_policy(args)
    if args.protocol:
        return _eval_protocol(args, spec, opened, workers)
    kwargs = _played_env(args, opened)
    first = kwargs["seed"]
    out = Path(args.out) if args.out else None
    group = f"{kwargs['scenario']}-{kwargs['num_objects']}"
    if "scenes" in kwargs:  # one episode per scene file unless --episodes says otherwise
        from rearrange.envs.config import EnvConfig

        EnvConfig(**kwargs)  # every scene file is checked before anything plays
        group = f"scenes ({len(kwargs['scenes'])} files)"
        args.episodes = args.episodes if args.episodes_given else len(kwargs["scenes"])
    _print_header("eval", opened, kwargs, args.episodes)
    kwargs.pop("seed")
    jobs = [
        EpisodeJob.of(group, kwargs, s, out and out.with_name(f"{out.stem}_failure_seed{s}.mp4"))
        for s in range(first, first + args.episodes)
    ]
    records = play_jobs(
        jobs,
        spec,
        workers,
        video_failures=args.video_failures,
        progress=f"eval {opened.label} on {group}",
        backend=args.backend,
        ray_address=args.ray_address,
    )
    summary = summarize(records)
    result = {
        "policy": opened.label,
        "trained_on": opened.trained_robot,
        "config": {**kwargs, "seed": first},
        **summary,
        "records": [r.to_dict() for r in records],
    }
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=2))
    print(json.dumps(summary, indent=2))
    if summary["unreached_motions"]:
        print(
            f"warning: {summary['unreached_motions']} primitive motions stopped short of a target "
            f"(records: unreached_motions)",
            file=sys.stderr,
        )
    if out:
        videos = sorted(out.parent.glob(f"{out.stem}_failure_seed*.mp4")) if args.video_failures else []
        print("wrote " + ", ".join(str(p) for p in [out, *videos]))
    return 0


def _eval_protocol(args, spec, opened, workers: int) -> int:
    from rearrange.evaluation.parallel import EpisodeJournal
    from rearrange.evaluation.protocol import PROTOCOL_SHAPES, PROTOCOLS, run_protocol, write_report
    from rearrange.policies.spec import PolicySpec

    settings = PROTOCOLS[args.protocol]
    shapes = args.shapes if args.shapes_given else PROTOCOL_SHAPES[args.protocol]
    out_dir = Path(args.out_dir or (Path(args.checkpoint) / "eval" if args.checkpoint else Path("outputs") / "eval"))
    played = _played_env(args, opened)
    _print_header("eval", opened, {**played, "shapes": shapes}, args.episodes, args.protocol)
    env_kwargs = {
        "robot": played["robot"],
        "max_steps": args.max_steps,
        "appearance": played["appearance"],
        **opened.env_overrides,
    }
    header = dict(
        protocol=args.protocol,
        policy=opened.identity,
        episodes=args.episodes,
        seed=args.seed,
        shapes=shapes,
        env=env_kwargs,
        video_failures=args.video_failures,
    )
    journal = EpisodeJournal(out_dir / "episodes.jsonl", header, resume=args.resume)
    if journal.done:
        print(f"--resume: {len(journal.done)} episodes already recorded in {journal.path}")
    common = dict(env_kwargs=env_kwargs, workers=workers, backend=args.backend, ray_address=args.ray_address)
    results = run_protocol(
        spec,
        settings,
        args.episodes,
        args.seed,
        shapes,
        video_failures=args.video_failures,
        video_dir=out_dir,
        journal=journal,
        **common,
    )
    reference = None
    if args.with_oracle and (spec.trained or spec.name != "oracle"):
        reference = run_protocol(PolicySpec("oracle"), settings, args.episodes, args.seed, shapes, **common)
    label = f"{opened.label} ({_robot_text(opened, played['robot'])})"
    paths = write_report(results, out_dir, label, reference)
    print(paths["markdown"].read_text())
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


def cmd_train(args) -> int:
    from rearrange.training import Trainer, load_config
    from rearrange.training.config import config_from_dict

    if args.resume:
        run_dir = Path(args.resume)
        saved = run_dir / "config.json"
        if not saved.is_file():
            raise ValueError(f"--resume {str(run_dir)!r} is not a run directory (no config.json in it)")
        from rearrange.training.config import apply_overrides

        try:
            data = json.loads(saved.read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"{saved} is not valid JSON ({err})") from None
        cfg = config_from_dict(apply_overrides(data, args.override))
    else:
        cfg = load_config(args.config, args.override)
        run_dir = Path(args.run_dir) if args.run_dir else Path("runs") / cfg.name
        if (run_dir / "checkpoints").is_dir() and any((run_dir / "checkpoints").iterdir()):
            raise ValueError(
                f"run directory {str(run_dir)!r} already has checkpoints: use --resume {run_dir} "
                f"to continue it, or --run-dir for a new run"
            )
    trainer = Trainer(cfg, run_dir, resume=bool(args.resume), trust_checkpoint=args.trust_checkpoint)
    try:
        trainer.run()
    finally:
        trainer.close()
    print(f"trained {trainer.iteration} iterations; run directory {run_dir}")
    return 0


def cmd_config_show(args) -> int:
    """Print the resolved, validated config of a file and overrides (its ``base:`` chain merged), as
    YAML; with ``--diff BASE``, only the keys whose values differ from BASE's, one per line."""
    import yaml

    from rearrange.training import load_config
    from rearrange.training.config import flat_differences

    config = load_config(args.config, args.overrides).to_dict()
    if args.diff is None:
        print(yaml.safe_dump(config, sort_keys=False, default_flow_style=False), end="")
        return 0
    base = load_config(args.diff).to_dict()
    differences = flat_differences(base, config)
    print(f"# {args.config}{' ' + ' '.join(args.overrides) if args.overrides else ''} against {args.diff}")
    for key, old, new in differences:
        print(
            f"{key}: {yaml.safe_dump(new, default_flow_style=True).strip().removesuffix('...').strip()}"
            f"   # {args.diff}: {yaml.safe_dump(old, default_flow_style=True).strip().removesuffix('...').strip()}"
        )
    if not differences:
        print("# no differences")
    return 0


def cmd_sweep(args) -> int:
    from rearrange.training.sweep import run_sweep

    run_sweep(args.sweep, args.sweep_dir)
    return 0


def cmd_scene_export(args) -> int:
    from rearrange.envs.config import EnvConfig
    from rearrange.envs.scene_files import save_scene

    config = EnvConfig(**_env_kwargs(args))
    path = save_scene(config.episode_scenario(args.seed), args.out)
    print(f"wrote {path}: scenario {config.scenario} with {config.num_objects} objects, seed {args.seed}")
    return 0


def cmd_scene_generate(args) -> int:
    from rearrange.envs.mesh_scenes import write_mesh_scenes

    text = args.num_objects.strip()
    low, _, high = text.partition("-")
    try:
        counts = (int(low), int(high or low))
    except ValueError:
        raise ValueError(f"--num-objects {text!r} must be N or LO-HI, e.g. 8-10") from None
    paths = write_mesh_scenes(args.out, args.count, counts, args.arrangement, args.seed)
    print(f"wrote {len(paths)} scene files ({args.arrangement}, {text} objects) and their meshes into {args.out}")
    return 0


BENCHMARKS = {
    "env": ("rearrange.bench.env", "primitives per second of the simulation (physics + rendering)"),
    "decide": ("rearrange.bench.decide", "time of one network decision per backbone and rotation mode"),
    "train": (
        "rearrange.bench.train",
        "training iterations per second of a config, split into env, decision, learning",
    ),
}


def _add_demo_command(sub) -> None:
    """The ``rearrange demo`` command's arguments."""
    demo = sub.add_parser("demo", help="run one episode and write a video of it")
    _add_env_arguments(demo)
    _add_policy_arguments(demo)
    demo.add_argument(
        "--scene",
        default=None,
        metavar="FILE",
        help="play this scene file (docs/scenes.md) instead of a seeded scenario",
    )
    demo.add_argument("--out", default="outputs/demo.mp4", help="video path (.mp4 or .gif)")
    demo.add_argument("--fps", type=_int_in(1), default=8)
    demo.add_argument("--strip", default=None, metavar="PNG", help="also write a few of the episode's frames as a PNG")
    demo.add_argument("--no-motion", action="store_true", help="one frame per primitive (no robot motion frames)")
    demo.set_defaults(func=cmd_demo)


def _add_eval_command(sub) -> None:
    """The ``rearrange eval`` command's arguments."""
    ev = sub.add_parser("eval", help="evaluate a policy on seeded scenarios and write JSON")
    _add_env_arguments(ev)
    _add_policy_arguments(ev)
    ev.add_argument(
        "--episodes",
        type=_int_in(1),
        default=None,
        help="episodes (per setting with --protocol; default 20, protocol 50)",
    )
    ev.add_argument(
        "--scenes",
        nargs="+",
        default=None,
        metavar="PATH",
        help="play scene files (docs/scenes.md; files or directories of them) instead of seeded scenarios: "
        "one episode per file by default, and the summary lists each scene's results",
    )
    ev.add_argument("--out", default=None, help="JSON results path")
    ev.add_argument(
        "--protocol",
        default=None,
        choices=["paper", "dev", "ablation"],
        help="'paper': the paper's settings (general 3/4/6/7, swap, clutter) on the novel test shapes, for "
        "reported results; on the development shapes, where levers are chosen: 'dev', the same settings, "
        "and 'ablation', the cheaper protocol of docs/ablations.md (general 4 and 7, swap); --shapes overrides",
    )
    ev.add_argument("--out-dir", default=None, help="with --protocol: where protocol.json/.md/.png go")
    ev.add_argument("--with-oracle", action="store_true", help="with --protocol: add the oracle as a reference row")
    ev.add_argument(
        "--video-failures",
        type=_int_in(0),
        default=0,
        metavar="N",
        help="write the first N failed episodes (of each setting, with --protocol) as videos in the "
        "demo's layout, beside --out or into --out-dir",
    )
    ev.add_argument(
        "--workers",
        default="1",
        metavar="N",
        help="simulator processes that play the episodes (default 1; 'auto': one per core); "
        "the records are those of --workers 1",
    )
    ev.add_argument(
        "--backend",
        default="process",
        choices=["process", "ray"],
        help="with --workers N: processes on this machine, or Ray actors on a Ray cluster",
    )
    ev.add_argument(
        "--ray-address",
        default=None,
        help="with --backend ray: the cluster to join (e.g. 10.0.0.1:6379; default: start a local one)",
    )
    ev.add_argument(
        "--resume",
        action="store_true",
        help="with --protocol: continue an interrupted evaluation from --out-dir's episodes.jsonl",
    )
    ev.set_defaults(func=cmd_eval)


def _add_train_command(sub) -> None:
    """The ``rearrange train`` command's arguments."""
    train = sub.add_parser("train", help="train the Q network by self-supervised trial and error")
    train.add_argument("--config", default="experiments/cpu.yaml", help="experiment YAML (see experiments/)")
    train.add_argument("--run-dir", default=None, help="where checkpoints and logs go (default runs/NAME)")
    train.add_argument("--resume", default=None, metavar="RUN_DIR", help="continue RUN_DIR from its last checkpoint")
    train.add_argument(
        "--trust-checkpoint",
        action="store_true",
        help="with --resume: read a checkpoint of an earlier version (format 1, pickled); only for runs you made",
    )
    train.add_argument(
        "override",
        nargs="*",
        help="config overrides, e.g. iterations=200 model.backbone=resnet50; "
        "with --resume only iterations, num_threads, device, "
        "checkpoint_every, keep_checkpoints and logging.*",
    )
    train.set_defaults(func=cmd_train)


def _add_export_command(sub) -> None:
    """The ``rearrange export`` command's arguments."""
    export = sub.add_parser("export", help="write a trained run's network and config as a small policy file")
    export.add_argument("run_dir", metavar="RUN_DIR", help="the training run")
    export.add_argument("--out", required=True, help="the policy file to write (e.g. policy.pt)")
    export.add_argument("--checkpoint", default=None, help="a checkpoint directory of RUN_DIR (default: the newest)")
    export.add_argument(
        "--trust-checkpoint",
        action="store_true",
        help="read a checkpoint of an earlier version (format 1, pickled): only for runs you made",
    )
    export.set_defaults(func=cmd_export)


def _add_sweep_command(sub) -> None:
    """The ``rearrange sweep`` command's arguments."""
    sweep = sub.add_parser("sweep", help="train a grid of experiment configs sequentially and collect results")
    sweep.add_argument("sweep", help="sweep YAML (see experiments/sweeps/*.yaml)")
    sweep.add_argument("--sweep-dir", default=None, help="default runs/sweep_NAME")
    sweep.set_defaults(func=cmd_sweep)


def _add_config_command(sub) -> None:
    """The ``rearrange config`` command's arguments."""
    config = sub.add_parser("config", help="experiment configs: print one resolved")
    config_sub = config.add_subparsers(dest="config_command", required=True)
    show = config_sub.add_parser(
        "show", help="print the resolved, validated config of a file and overrides (YAML), or what differs from --diff"
    )
    show.add_argument("config", metavar="CONFIG", help="an experiment file (its base: chain is merged)")
    show.add_argument("overrides", nargs="*", metavar="KEY=VALUE", help="overrides, as for train (section.key=value)")
    show.add_argument(
        "--diff", default=None, metavar="BASE", help="print only the keys whose values differ from BASE's"
    )
    show.set_defaults(func=cmd_config_show)


def _add_scene_command(sub) -> None:
    """The ``rearrange scene`` command's arguments."""
    scene = sub.add_parser("scene", help="scene files: export a seeded scenario, or generate mesh scenes")
    scene_sub = scene.add_subparsers(dest="scene_command", required=True)
    export_scene = scene_sub.add_parser("export", help="write a seeded scenario as a scene file that reproduces it")
    _add_env_arguments(export_scene)
    export_scene.add_argument("--out", required=True, help="the scene file to write (.yaml, .yml or .json)")
    export_scene.set_defaults(func=cmd_scene_export)
    generate = scene_sub.add_parser(
        "generate", help="write seeded scene files of generated block meshes (with the meshes) into a directory"
    )
    generate.add_argument("--out", required=True, metavar="DIR", help="directory for the scene files and meshes/")
    generate.add_argument("--count", type=_int_in(1), default=20, help="scene files to write (default 20)")
    generate.add_argument(
        "--num-objects", default="8-10", help="objects per scene: N or a range LO-HI within 1-10 (default 8-10)"
    )
    generate.add_argument("--arrangement", default="spread", choices=["spread", "clutter"])
    generate.add_argument("--seed", type=_int_in(0), default=0, help="seed of the first scene")
    generate.set_defaults(func=cmd_scene_generate)


def _add_bench_command(sub) -> None:
    """The ``rearrange bench`` command's arguments."""
    bench = sub.add_parser(
        "bench", help="benchmarks: env (primitives/s), decide (network decision time), train (iterations/s)"
    )
    bench_sub = bench.add_subparsers(dest="benchmark", required=True)
    for name, (module, help_text) in BENCHMARKS.items():
        b = bench_sub.add_parser(name, help=help_text)
        importlib.import_module(module).add_arguments(b)
        b.set_defaults(func=lambda a, m=module: importlib.import_module(m).run(a))


COMMANDS = (
    _add_demo_command,
    _add_eval_command,
    _add_train_command,
    _add_export_command,
    _add_sweep_command,
    _add_config_command,
    _add_scene_command,
    _add_bench_command,
)
"""Each command's parser builder, in the order ``rearrange --help`` lists them."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rearrange", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for add_command in COMMANDS:
        add_command(sub)
    return parser


REMOVED_FLAGS = {
    "--skip-tried-radius": "policy.skips.tried_radius=M (or null: off)",
    "--place-template": "model.eq4.template=NAME",
    "--place-occupancy-weight": "model.eq4.occupancy_weight=W",
    "--tried-put-backs": "env.tried_put_backs=true (or false)",
}
"""Flags that duplicated ``--decision``: each is refused, naming its ``--decision`` form."""


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    for arg in argv:
        flag = arg.split("=", 1)[0]
        if flag in REMOVED_FLAGS:
            print(f"rearrange: error: {flag} was removed: give --decision {REMOVED_FLAGS[flag]}", file=sys.stderr)
            return 2
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit_:  # argparse's usage errors (status 2) and --help (0): a status, not an exception
        return int(exit_.code or 0)
    if args.command == "eval":
        args.shapes_given = any(a == "--shapes" or a.startswith("--shapes=") for a in argv)
        args.episodes_given = args.episodes is not None
        if args.episodes is None:
            args.episodes = 50 if args.protocol else 20
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as err:  # bad input (CheckpointError too): what is wrong, no traceback
        print(f"rearrange: error: {err}", file=sys.stderr)
        return 2


def run() -> None:
    """The ``rearrange`` command: ``main``, then exit with its status."""
    status = main()
    # Nothing is collected after this: the interpreter's teardown would otherwise run full collections
    # over the half a million objects that torch, TorchRL and the simulator hold, about 1 s of every command.
    gc.freeze()
    sys.exit(status)


if __name__ == "__main__":
    run()
