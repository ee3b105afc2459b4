"""Pictures and videos of episodes: what the robot sees, what it should achieve, what it did."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from rearrange.envs.actions import Primitive, decode_action

PANEL = 256  # side of each panel in a demo frame (pixels)
PRIMITIVE_COLORS = {Primitive.PUSH: (255, 170, 0), Primitive.GRASP: (0, 220, 90), Primitive.PLACE: (255, 60, 200)}


def to_uint8_image(chw_or_hwc: np.ndarray) -> np.ndarray:
    """[3, H, W] or [H, W, 3] float in [0, 1] (or uint8) -> [H, W, 3] uint8."""
    img = np.asarray(chw_or_hwc)
    if img.ndim == 3 and img.shape[0] == 3 and img.shape[-1] != 3:
        img = img.transpose(1, 2, 0)
    if img.dtype != np.uint8:
        img = (np.clip(img, 0, 1) * 255).astype(np.uint8)
    return np.ascontiguousarray(img)


def depth_to_rgb(depth: np.ndarray, max_height: float = 0.08) -> np.ndarray:
    """Height map [1, H, W] or [H, W] metres -> [H, W, 3] uint8 with a perceptual colour map."""
    d = np.asarray(depth).reshape(np.asarray(depth).shape[-2:])
    scaled = (np.clip(d / max_height, 0, 1) * 255).astype(np.uint8)
    return cv2.cvtColor(cv2.applyColorMap(scaled, cv2.COLORMAP_VIRIDIS), cv2.COLOR_BGR2RGB)


def _panel(img: np.ndarray, title: str) -> np.ndarray:
    out = cv2.resize(img, (PANEL, PANEL), interpolation=cv2.INTER_NEAREST if img.shape[0] <= PANEL else cv2.INTER_AREA)
    out = np.ascontiguousarray(out)
    cv2.rectangle(out, (0, 0), (PANEL, 18), (0, 0, 0), -1)
    cv2.putText(out, title, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def mark_action(
    img: np.ndarray, primitive: int, rotation: int, row: int, col: int, num_rotations: int, heightmap_pixels: int = 224
) -> np.ndarray:
    """Draw the action on a heightmap-frame image: a circle at the pixel and an arrow along angle k
    (image x = column = world x, image y = row = world y). ``img`` may be the heightmap resized;
    (row, col) are pixels of the ``heightmap_pixels``-sized heightmap."""
    img = np.ascontiguousarray(img.copy())
    color = PRIMITIVE_COLORS[Primitive(primitive)]
    scale = img.shape[0] / heightmap_pixels
    angle = rotation * 2 * np.pi / num_rotations
    c = (int(col * scale), int(row * scale))
    tip = (int(c[0] + 18 * scale * np.cos(angle)), int(c[1] + 18 * scale * np.sin(angle)))
    cv2.circle(img, c, int(6 * scale), color, 2)
    cv2.arrowedLine(img, c, tip, color, 2, tipLength=0.3)
    return img


class DemoFrames:
    """Builds demo frames: a third-person view beside the overhead camera, the goal image and the
    current colour/height maps, with a caption."""

    def __init__(self, env, motion_every: int | None = 8):
        self.env = env
        self.frames: list[np.ndarray] = []
        self.observed: list[int] = []  # the index in ``frames`` of each observation's frame (reset, each step)
        self.caption = "reset"
        self._obs_panels = None
        self.motion_every = motion_every  # control steps between frames during a primitive (None: none)
        self._tick = 0

    def third_person(self) -> np.ndarray:
        return self.env.task.render_rgb_array()[0].cpu().numpy()

    def observe(self, td, action=None):
        """Refresh the observation panels from ``td`` (after a reset or a step) and add a frame."""
        task = self.env.task
        current = to_uint8_image(td["color_heightmap"].cpu().numpy())
        if action is not None:
            current = mark_action(
                cv2.resize(current, (PANEL, PANEL), interpolation=cv2.INTER_NEAREST),
                *action,
                self.env.config.num_rotations,
                self.env.config.heightmap_pixels,
            )
        self._obs_panels = [
            _panel(task.capture_rgbd().rgb, "overhead camera"),
            _panel(task.goal_rgbd.rgb, "goal image"),
            _panel(current, "colour heightmap"),
            _panel(depth_to_rgb(td["depth_heightmap"].cpu().numpy()), "height map"),
            _panel(to_uint8_image(td["goal_color_heightmap"].cpu().numpy()), "goal heightmap"),
        ]
        self.observed.append(len(self.frames))
        self.add_frame()

    def on_control_step(self):
        self._tick += 1
        if self.motion_every and self._obs_panels is not None and self._tick % self.motion_every == 0:
            self.add_frame()

    def add_frame(self):
        top = np.hstack([_panel(self.third_person(), "robot"), *self._obs_panels[:2]])
        bottom = np.hstack(self._obs_panels[2:])
        frame = np.vstack([top, bottom])
        # two caption lines, every frame alike (a video's frames share one size): " | " starts the second
        bar = np.zeros((44, frame.shape[1], 3), np.uint8)
        for i, line in enumerate(self.caption.split(" | ", 1)):
            cv2.putText(bar, line, (6, 18 + 20 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        self.frames.append(np.vstack([frame, bar]))


class EpisodeVideo:
    """Records episodes in the demo's layout, as an observer of ``run_episode``
    (``on_reset``, ``on_action`` before each primitive, ``on_step`` after it); ``write`` ends it
    with the reason the episode ended and writes the video."""

    def __init__(self, env, motion_every: int | None = 8):
        self.env = env
        self.demo = DemoFrames(env, motion_every=motion_every)
        if motion_every:
            env.motion.on_control_step = self.demo.on_control_step  # third-person frames while the robot moves
        self._step = 0
        self._action = None

    def on_reset(self, td):
        self.demo.frames.clear()
        self.demo.observed.clear()
        self.demo.caption, self._step = f"seed {self.env.scenario.seed}: reset", 0
        self.demo.observe(td)

    def on_action(self, td):
        self._step += 1
        self._action = tuple(int(v) for v in decode_action(int(td["action"]), *self.env.action_shape[1:]))
        primitive, rotation, row, col = self._action
        self.demo.caption = f"step {self._step}: {Primitive(primitive).name} k={rotation} at ({row}, {col})"

    def on_step(self, td):
        nxt = td["next"]
        self.demo.caption += (
            f"  reward {float(nxt['reward']):+.3f}  max goal error {float(nxt['max_goal_error']) * 100:.1f} cm"
        )
        self.demo.observe(nxt, self._action)

    def write(self, path: str | Path, summary: str, fps: int = 8) -> Path:
        """Hold a last frame captioned ``summary`` for a second and write the video."""
        self.demo.caption = summary
        for _ in range(max(1, fps)):
            self.demo.add_frame()
        return write_video(self.demo.frames, path, fps=fps)

    def write_strip(self, path: str | Path, count: int = 4, scale: float = 0.6) -> Path:
        """A PNG of ``count`` frames in a two-column grid, scaled by ``scale``: the reset, steps evenly
        spaced between, and the last frame (after ``write``, the one captioned with the outcome)."""
        observed = self.demo.observed
        if not observed:
            raise ValueError("no episode recorded: play one before writing its strip")
        chosen = [observed[round(i * (len(observed) - 1) / max(1, count - 2))] for i in range(count - 1)]
        frames = [self.demo.frames[i] for i in chosen] + [self.demo.frames[-1]]
        frames = [cv2.resize(f, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) for f in frames]
        if len(frames) % 2:
            frames.append(np.zeros_like(frames[0]))
        grid = np.vstack([np.hstack(frames[i : i + 2]) for i in range(0, len(frames), 2)])
        path = Path(path)
        if path.suffix.lower() != ".png":
            raise ValueError(f"strip path {str(path)!r} must end in .png")
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
        return path


def write_video(frames: list[np.ndarray], path: str | Path, fps: int = 10) -> Path:
    """Write frames as MP4 (``.mp4``, via imageio-ffmpeg) or GIF (``.gif``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not frames:
        raise ValueError("no frames to write")
    if path.suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    elif path.suffix.lower() == ".mp4":
        import imageio.v2 as imageio

        with imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=2) as writer:
            for f in frames:
                writer.append_data(f)
    else:
        raise ValueError(f"video path {str(path)!r} must end in .mp4 or .gif")
    return path


def q_map_to_rgb(q: np.ndarray, lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """[H, W] Q values -> [H, W, 3] uint8 heat map (inferno), scaled to [lo, hi] (default: its range)."""
    q = np.asarray(q, dtype=np.float32)
    lo = float(q.min()) if lo is None else lo
    hi = float(q.max()) if hi is None else hi
    scaled = ((q - lo) / max(hi - lo, 1e-6) * 255).clip(0, 255).astype(np.uint8)
    return cv2.cvtColor(cv2.applyColorMap(scaled, cv2.COLORMAP_INFERNO), cv2.COLOR_BGR2RGB)


def q_maps_panel(td, action_value) -> np.ndarray:
    """Current and goal colour heightmaps beside the PUSH / GRASP / PLACE Q maps (max over
    rotations, each on its own scale, the argmax circled): one image for logs and notebooks."""
    q = np.asarray(action_value.reshape(action_value.shape[-4:]))  # [3, R, H, W]
    panels = [
        _panel(to_uint8_image(td["color_heightmap"].cpu().numpy()), "current"),
        _panel(to_uint8_image(td["goal_color_heightmap"].cpu().numpy()), "goal"),
    ]
    for p in Primitive:
        best = q[p].max(axis=0)
        img = cv2.resize(q_map_to_rgb(best), (PANEL, PANEL), interpolation=cv2.INTER_NEAREST)
        i, j = np.unravel_index(np.argmax(best), best.shape)
        scale = PANEL / best.shape[0]
        cv2.circle(img, (int((j + 0.5) * scale), int((i + 0.5) * scale)), 8, (0, 255, 255), 2)
        panels.append(_panel(img, f"{p.name} Q (max {best.max():.2f})"))
    return np.hstack(panels)
