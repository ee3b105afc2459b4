"""Draw docs/figures/architecture.svg: the data flow from camera to action, from transition to loss,
and from the env's TensorDict (observation, outcome and privileged keys) to the evaluation report.

The SVG is committed, so building the docs needs no generation step. After changing this file, run
``.venv/bin/python docs/figures/make_architecture.py`` and commit the new SVG. The output is
deterministic (fixed hash salt, no date), so an unchanged figure gives an unchanged file.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

OUT = Path(__file__).with_name("architecture.svg")

# colours by kind of step
SIM = "#dbeafe"  # simulation / environment (ManiSkill3, RearrangeEnv)
PERCEPT = "#e0f2fe"  # observations
TRUNK = "#fef3c7"  # feature extraction
HEAD = "#dcfce7"  # heads and correlation terms
ACT = "#fce7f3"  # action selection
LEARN = "#ede9fe"  # replay and loss
OUTCOME = "#f1f5f9"  # outcome keys of a step
PRIV = "#fee2e2"  # privileged keys: the simulator's ground truth
EVAL = "#ffedd5"  # episodes, records, summaries, the report
EDGE = "#334155"


def box(ax, x, y, w, h, title, body="", color="white", title_size=8.6, body_size=7.4):
    """A rounded box with a bold title line and a body; (x, y) is the lower-left corner."""
    ax.add_patch(
        FancyBboxPatch(
            (x, y), w, h, boxstyle="round,pad=0.25,rounding_size=0.8", linewidth=1.0, edgecolor=EDGE, facecolor=color
        )
    )
    top = y + h - 0.9
    ax.text(x + w / 2, top, title, ha="center", va="top", fontsize=title_size, fontweight="bold", color="#0f172a")
    if body:
        ax.text(
            x + w / 2, top - 2.2, body, ha="center", va="top", fontsize=body_size, color="#1e293b", linespacing=1.35
        )
    return dict(l=x, r=x + w, b=y, t=y + h, cx=x + w / 2, cy=y + h / 2)


def arrow(ax, start, end, label=None, label_xy=None, style="-|>", dashed=False, connection="arc3"):
    ax.add_patch(
        FancyArrowPatch(
            start,
            end,
            arrowstyle=style,
            mutation_scale=11,
            linewidth=1.1,
            color=EDGE,
            linestyle="--" if dashed else "-",
            connectionstyle=connection,
            shrinkA=1,
            shrinkB=1,
        )
    )
    if label:
        lx, ly = label_xy if label_xy else ((start[0] + end[0]) / 2, (start[1] + end[1]) / 2 + 0.8)
        ax.text(lx, ly, label, ha="center", va="bottom", fontsize=6.8, color="#475569", style="italic")


def polyline(ax, points, label=None, label_xy=None):
    """Straight segments through ``points``, an arrow head on the last one."""
    xs, ys = zip(*points)
    ax.plot(xs[:-1], ys[:-1], color=EDGE, linewidth=1.1, solid_capstyle="round")
    arrow(ax, points[-2], points[-1])
    if label:
        ax.text(*label_xy, label, ha="center", va="bottom", fontsize=6.8, color="#475569", style="italic")


def frame(ax, x, y, w, h, label, label_size, **text_kwargs):
    """A dashed frame around a group of boxes, its label inside the top-left corner."""
    ax.add_patch(
        FancyBboxPatch(
            (x, y),
            w,
            h,
            boxstyle="round,pad=0.2,rounding_size=1.2",
            linewidth=1.0,
            edgecolor="#64748b",
            facecolor="none",
            linestyle="--",
        )
    )
    ax.text(x + 1, y + h - 0.8, label, fontsize=label_size, color="#475569", fontweight="bold", va="top", **text_kwargs)


def draw() -> plt.Figure:
    fig = plt.figure(figsize=(16.6, 13.7))
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(0, 166)
    ax.set_ylim(0, 137)
    ax.axis("off")
    A = 37  # the acting lane lies above the learning and evaluation lanes

    # ------------------------------------------------------------------ acting: camera -> action
    ax.text(
        1,
        A + 98.6,
        "Acting: one decision per primitive  (RearrangeActor on RearrangeEnv's TensorDict)",
        fontsize=11,
        fontweight="bold",
        va="top",
        color="#0f172a",
    )

    cam = box(
        ax,
        1,
        A + 70,
        19,
        17,
        "Overhead RGB-D camera",
        "ManiSkill3 / SAPIEN task\nTabletopRearrange-v1\ncapture_rgbd(): RGB + metric\ndepth, intrinsics, extrinsics",
        SIM,
    )
    hm = box(
        ax,
        24,
        A + 62,
        24,
        29,
        "Heightmaps",
        "rgbd_to_heightmaps: back-project,\nz-buffer per cell (VPG)\n\n"
        "color_heightmap   [3, H, W]\ndepth_heightmap   [1, H, W]\n"
        "goal_*  (goal scene, robot away)\ngrasp_*, grasp_pixel\n(view before the last GRASP)\n"
        "primitive_mask [3], holding [1]",
        PERCEPT,
    )
    trunks = box(
        ax,
        52,
        A + 60,
        26,
        31,
        "Two trunks: FeatureExtractor",
        "colour trunk  +  depth trunk\ndensenet121 | resnet50 |\nvgg16 | resnet18\n\n"
        "φ(o) = cat(colour, depth features)\n[N, 2C, H/s, W/s], s = feature_stride (32; 8 or 16)\n\n"
        "for o_t, goal o_g, pre-grasp o_t-1,\nin R rotations (RotationFrames:\nfaithful = rotate input R times,\nfast = quarter-turn frames)",
        TRUNK,
    )
    push = box(
        ax, 82, A + 81, 28, 10, "PUSH head: PushHead", "FCN on φ(o_t), bilinear upsample\n→ Q_push [R, H, W]", HEAD
    )
    grasp = box(
        ax,
        82,
        A + 66.5,
        28,
        12.5,
        "GRASP: Eq. 3 + GraspHead",
        "φ'(o_t) = φ(o_t) − s·φ(o_t),\ns = goal_similarity(φ(o_t), φ(o_g))\n→ FCN → Q_grasp [R, H, W]",
        HEAD,
    )
    place = box(
        ax,
        82,
        A + 50,
        28,
        14.5,
        "PLACE: Eq. 4, PlaceHead",
        "similarity: crop of φ(o_t-1) at\ngrasp_pixel, turned by θ_k, vs φ(o_g)\n− depth occupancy (current, goal,\npre-grasp depth) → Q_place [R, H, W]",
        HEAD,
    )
    # the Q network: trunks and heads
    frame(ax, 50.5, A + 48, 61, 46.2, "RearrangeQNet  (TensorDictModule around RearrangeQNetwork)", 7.4)
    qnet_bottom_y = A + 47.8
    av = box(ax, 114, A + 80, 19, 11, "action_value", "float32 [3, R, H, W]\n(RearrangeQNet)", ACT)
    mask = box(ax, 114, A + 65, 19, 11, "PrimitiveMask", "primitive_mask → −inf\nmasked_action_value [3RHW]", ACT)
    amax = box(
        ax,
        114,
        A + 50,
        19,
        11,
        "argmax",
        "QValueModule (+ EGreedy-\nModule over legal actions)\n→ action int64 []",
        ACT,
    )
    env = box(
        ax,
        137,
        A + 50,
        22,
        41,
        "RearrangeEnv.step",
        "decode_action(action)\n→ (primitive, k, row, col)\n\npixel_to_world: (x, y)\nyaw θ_k = 2πk / R\n\n"
        "Primitives.push / grasp /\nplace: Cartesian waypoints,\npd_ee_pose's IK -> arm\njoint targets,\nphysics, re-render\n\n"
        "→ next: observation,\noutcome and privileged\nkeys, reward, done",
        SIM,
    )

    arrow(ax, (cam["r"], cam["cy"]), (hm["l"], cam["cy"]), "RGB-D")
    arrow(ax, (hm["r"], A + 76), (trunks["l"], A + 76))
    arrow(ax, (trunks["r"], A + 87), (push["l"], push["cy"]))
    arrow(ax, (trunks["r"], A + 76), (grasp["l"], grasp["cy"]))
    arrow(ax, (trunks["r"], A + 65), (place["l"], place["cy"] + 2))
    arrow(
        ax,
        (hm["cx"], hm["b"]),
        (place["l"], place["b"] + 3.5),
        "depth maps, grasp_pixel",
        label_xy=(66, A + 52.2),
        connection="angle,angleA=-90,angleB=180,rad=3",
    )
    arrow(ax, (push["r"], push["cy"]), (av["l"], av["cy"] + 2.5))
    arrow(ax, (grasp["r"], grasp["cy"]), (av["l"], av["cy"] - 1))
    arrow(ax, (place["r"], place["cy"]), (av["l"], av["b"] + 1))
    arrow(ax, (av["cx"], av["b"]), (mask["cx"], mask["t"]))
    arrow(ax, (mask["cx"], mask["b"]), (amax["cx"], amax["t"]))
    arrow(ax, (amax["r"], amax["cy"]), (env["l"], amax["cy"]), "action")
    # the next observation closes the loop
    polyline(
        ax,
        [(env["cx"], env["t"]), (env["cx"], A + 95.5), (cam["cx"], A + 95.5), (cam["cx"], cam["t"])],
        "next observation (one primitive per step, until completed or the step limit)",
        (80, A + 95.8),
    )

    # ------------------------------------------------------------------ the TensorDict both lanes read
    ax.plot([1, 165], [A + 46.3, A + 46.3], color="#94a3b8", linewidth=0.8, linestyle=":")
    td_l, td_r, td_b, td_t = 1, 28, 2, 78
    ax.add_patch(
        FancyBboxPatch(
            (td_l, td_b),
            td_r - td_l,
            td_t - td_b,
            boxstyle="round,pad=0.25,rounding_size=0.8",
            linewidth=1.0,
            edgecolor=EDGE,
            facecolor=SIM,
        )
    )
    ax.text(
        (td_l + td_r) / 2,
        td_t - 0.9,
        "RearrangeEnv's TensorDict",
        ha="center",
        va="top",
        fontsize=8.6,
        fontweight="bold",
        color="#0f172a",
    )
    ax.text(
        (td_l + td_r) / 2,
        td_t - 3.1,
        'reset(): at the root; step(td): under "next"\nevery key has a spec (observation_spec,\nreward_spec, done_spec)',
        ha="center",
        va="top",
        fontsize=7.0,
        color="#1e293b",
        linespacing=1.35,
    )
    obs = box(
        ax,
        2.5,
        44,
        24,
        23,
        "observation keys",
        "color_ / depth_heightmap,\ngoal_*, grasp_*, grasp_pixel,\nholding, primitive_mask,\nrotation_mask, tried_actions,\n"
        "put_back_mask, step_count\n\nthe policy's in_keys read these",
        PERCEPT,
        title_size=8.0,
        body_size=7.0,
    )
    outcome = box(
        ax,
        2.5,
        23.5,
        24,
        17.5,
        "outcome keys",
        "OUTCOME_KEYS: grasp_success,\npush_success, completed,\nmotion_unreached,\nout_of_workspace,\n"
        "max_ / mean_goal_error;\nreward, done, terminated, truncated",
        OUTCOME,
        title_size=8.0,
        body_size=7.0,
    )
    privileged = box(
        ax,
        2.5,
        3.5,
        24,
        17.5,
        "privileged keys",
        "PRIVILEGED_KEYS: object_positions,\ngoal_positions, object_mask,\nheld_object, object_colors\n\n"
        "the simulator's ground truth,\nnever given to the policy\n(in no policy's in_keys)",
        PRIV,
        title_size=8.0,
        body_size=7.0,
    )
    polyline(
        ax,
        [(env["cx"], env["b"]), (env["cx"], 80.5), ((td_l + td_r) / 2, 80.5), ((td_l + td_r) / 2, td_t + 0.3)],
        "every step's TensorDict: observation, outcome and privileged keys",
        (124, 80.8),
    )

    # ------------------------------------------------------------------ learning: transition -> loss
    X = 32  # the learning and evaluation lanes start right of the TensorDict
    ax.text(
        X,
        77.8,
        "Learning: one update per iteration  (Trainer.learn, RearrangementLoss)",
        fontsize=11,
        fontweight="bold",
        va="top",
        color="#0f172a",
    )
    trans = box(
        ax,
        X,
        47,
        19,
        22,
        "Transition",
        "obs, action,\nnext: reward, done,\nterminated, grasp_success,\npush_success\n(compress: uint8 colour,\nfloat16 depth)",
        LEARN,
    )
    replay = box(
        ax,
        X + 23,
        47,
        22,
        22,
        "Prioritized replay",
        "TensorDictPrioritized-\nReplayBuffer, priority =\ntd_error (as VPG)\n\nbatch = the new transition\n+ (batch_size − 1) sampled",
        LEARN,
    )
    executed = box(
        ax,
        X + 49,
        58,
        28,
        14,
        "Q at the executed action only",
        "RearrangeQNet.executed_values(td, action)\n(+ GRASP mirror k + R/2 if symmetric_grasp):\nonly the trunk views and head it needs",
        HEAD,
    )
    label = box(
        ax,
        X + 49,
        42,
        28,
        13,
        "Label y",
        "γ = 0 (default, the paper): y = reward\nγ > 0: y = r + γ·(1 − terminated)·\nmax over legal a' of Q_target(s', a')",
        LEARN,
    )
    huber = box(
        ax,
        X + 81,
        47,
        24,
        22,
        "Huber TD per primitive (Eq. 2)",
        "huber_loss(Q − y), δ = 1\n× priority_weight\n\nloss_push, loss_grasp, loss_place:\nmean over the samples of\nthat primitive (0 if none)\nloss = their sum",
        LEARN,
    )
    step = box(
        ax,
        X + 109,
        47,
        24,
        22,
        "Update",
        "loss.backward(): gradient\nonly at the executed\n(primitive, rotation, pixel)\n\nSGD / Adam step\nSoftUpdate / HardUpdate\nif γ > 0\n\ntd_error = |Q − y|\n→ new priorities",
        LEARN,
    )
    arrow(ax, (obs["r"], trans["cy"] + 3), (trans["l"], trans["cy"] + 3), "obs")
    polyline(
        ax,
        [(outcome["r"], outcome["t"] - 3), (30, outcome["t"] - 3), (30, trans["b"] + 4), (trans["l"], trans["b"] + 4)],
    )
    ax.text(30.6, trans["b"] + 1.2, "next", ha="left", va="bottom", fontsize=6.8, color="#475569", style="italic")
    arrow(ax, (trans["r"], trans["cy"]), (replay["l"], replay["cy"]))
    arrow(ax, (replay["r"], 62), (executed["l"], executed["cy"]), "batch")
    arrow(ax, (replay["r"], 52), (label["l"], label["cy"]))
    arrow(ax, (executed["r"], executed["cy"]), (huber["l"], 62), "Q")
    arrow(ax, (label["r"], label["cy"]), (huber["l"], 52), "y")
    arrow(ax, (huber["r"], huber["cy"]), (step["l"], step["cy"]), "loss")
    polyline(
        ax,
        [(step["cx"], step["b"]), (step["cx"], 40.2), (replay["cx"], 40.2), (replay["cx"], replay["b"])],
        "update_tensordict_priority(td_error)",
        (X + 93, 40.5),
    )
    # the network is shared between acting and learning
    link_x = executed["cx"] + 6
    arrow(ax, (link_x, qnet_bottom_y), (link_x, executed["t"] + 0.3), dashed=True, style="-")
    ax.text(
        link_x + 1,
        executed["t"] + 1.0,
        "the same RearrangeQNet, in train mode",
        fontsize=6.8,
        color="#475569",
        style="italic",
        ha="left",
    )

    # ------------------------------------------------------------------ evaluation: episode -> report
    ax.plot([X, 165], [38.5, 38.5], color="#94a3b8", linewidth=0.8, linestyle=":")
    ax.text(
        X,
        36.8,
        "Evaluating: one episode loop, its records, the report  (rearrange.evaluation)",
        fontsize=11,
        fontweight="bold",
        va="top",
        color="#0f172a",
    )
    loop = box(
        ax,
        X + 2,
        6,
        27,
        21,
        "One episode loop",
        "run_episode(env, policy)\n≡ env.rollout(policy=...)\n\nreset(), then td = policy(td),\nenv.step(td) until done;\n"
        "keeps EPISODE_KEYS (no heightmaps):\naction, privileged keys, next:\nprivileged + outcome keys, reward, done\n→ episode TensorDict [T]",
        EVAL,
    )
    record = box(
        ax,
        X + 33,
        6,
        29,
        21,
        "record_from_episode",
        "→ EpisodeRecord: completed,\nterminated_reason, steps,\nprimitives, grasp successes,\nunreached_motions, goal errors\n\n"
        "episode_facts → failure_cause:\nfrom the actions, outcome and\nprivileged keys (no observation),\none of FAILURE_CAUSES; None if completed",
        EVAL,
    )
    # parallel workers play seeds through the same loop
    frame(
        ax,
        X + 0.5,
        4.5,
        63,
        27,
        "play_jobs: workers=N processes or Ray actors, each plays its\nseeds (play_seed) through this loop: the records of workers=1",
        7.0,
        linespacing=1.3,
    )
    summary = box(
        ax,
        X + 68,
        6,
        28,
        21,
        "summarize(records)",
        "one setting's summary:\ncompletion_rate ± stderr,\nmean_steps (planning steps),\ngrasp_success_rate,\n"
        "grasp_after_push_success_rate,\nplace errors, put-backs,\nfailure_causes (count_causes)",
        EVAL,
    )
    report = box(
        ax,
        X + 100,
        6,
        33,
        21,
        "run_protocol → write_report",
        "PAPER_SETTINGS: general-3, -4, -6, -7,\nswap-3, clutter-5; 50 seeds each\n\n"
        "protocol.json: summaries + records\nprotocol.md: tables beside the paper\nprotocol.png: completion, steps,\nfailure causes",
        EVAL,
    )
    polyline(
        ax,
        [(outcome["r"], outcome["b"] + 2.5), (30, outcome["b"] + 2.5), (30, loop["t"] - 5), (loop["l"], loop["t"] - 5)],
    )
    arrow(ax, (privileged["r"], privileged["cy"]), (loop["l"], privileged["cy"]), "steps")
    arrow(ax, (loop["r"], loop["cy"]), (record["l"], loop["cy"]), "[T]")
    arrow(ax, (record["r"] + 1.5, record["cy"]), (summary["l"], record["cy"]), "records")
    arrow(ax, (summary["r"], summary["cy"]), (report["l"], summary["cy"]), "per setting")
    polyline(
        ax,
        [(report["cx"], report["b"]), (report["cx"], 1.6), (X + 32, 1.6), (X + 32, 4.3)],
        "protocol_jobs: one EpisodeJob per (setting, seed)",
        (X + 82, 1.9),
    )
    return fig


def main() -> None:
    plt.rcParams.update(
        {
            "svg.fonttype": "none",
            "svg.hashsalt": "rearrange-architecture",
            "font.family": "sans-serif",
            "font.sans-serif": ["DejaVu Sans", "Arial", "Helvetica", "Liberation Sans"],
        }
    )
    fig = draw()
    fig.savefig(OUT, format="svg", metadata={"Date": None})
    plt.close(fig)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
