"""``evaluate.py --video N``: episode N of every evaluated policy, side by side, as an MP4 or a GIF.

The episode is replayed from its seed (``env.reset(seed=seed + N)``, the policy reset alike), so a
resumed run or a finished folder makes the same video as the sweep itself would. Each policy plays it
through the one episode runner (:func:`stressbot_gym.evaluation.runner.run_episode`); a step hook
keeps only the state (positions, headings, the action), which is small, and the frames are drawn
while they are written, one per step, so memory does not grow with the episode. A panel is a frame of
the fast numpy rasteriser (:class:`stressbot_gym.render.raster.RasterRenderer`: robots coloured by group
pattern, heading ticks, goals, trails) under a title bar with the policy, the step, the group it
activates and ``u``, and at its end the outcome; a policy that finished early holds its last frame.
A heading line on top names the env, the episode and its seed.

Writers: GIF with Pillow (always installed, matplotlib needs it), MP4 (H.264) with imageio and its
ffmpeg binary, an optional extra: ``pip install -e '.[video]'``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stressbot_gym.evaluation.runner import make_env, plain_action, run_episode
from stressbot_gym.io import replace_path, reserve
from stressbot_gym.types import PolicySource

FORMATS = ("mp4", "gif")
PANEL_PX = 320
"""Side of one policy's square frame [px] (a multiple of 16, as H.264 encoders want)."""
BAR_PX = 32
"""Height of a title bar [px] (header and panel titles; keeps frame sides multiples of 16)."""
MAX_COLUMNS = 3
DEFAULT_FPS = 10
VIDEO_MISSING = (
    "--video-format mp4 needs imageio and its ffmpeg binary: pip install -e '.[video]' "
    "(or pip install imageio imageio-ffmpeg); --video-format gif needs nothing more"
)


def check_writer(fmt: str) -> None:
    """``ValueError`` (unknown format) or ``ImportError`` (writer missing) before any work is done."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown video format {fmt!r}; choose one of {', '.join(FORMATS)}")
    if fmt == "mp4":
        try:
            import imageio.v2  # noqa: F401
            import imageio_ffmpeg

            imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError):
            raise ImportError(VIDEO_MISSING) from None


def video_name(episode: int, fmt: str) -> str:
    """The file name of episode ``episode``'s video in a run folder."""
    return f"video_episode{episode}.{fmt}"


class _Track:
    """One policy's replayed episode: the state after every step, the actions, the outcome."""

    def __init__(self, label: str, scenario: Any, positions: Any, headings: Any, goals: Any) -> None:
        self.label = label
        self.scenario = scenario
        self.goals = np.array(goals, dtype=np.float64)
        self.positions = [np.array(positions, dtype=np.float64)]
        self.headings = [np.array(headings, dtype=np.float64)]
        self.actions: list[tuple[int, float] | Any] = [None]
        self.outcome = ""

    def on_step(self, step: int, action: Any, obs: Any, reward: float, info: dict[str, Any]) -> None:
        sim = info.get("positions"), info.get("headings")
        self.positions.append(np.array(sim[0], dtype=np.float64))
        self.headings.append(np.array(sim[1], dtype=np.float64))
        self.actions.append(plain_action(action))

    def __len__(self) -> int:
        return len(self.positions)


def replay(
    config: dict[str, Any], policies: Sequence[tuple[str, str]], episode: int, registry: PolicySource
) -> list[_Track]:
    """Every policy on episode ``episode`` of the sweep ``config`` (its seed), the states recorded."""
    from stressbot_gym.evaluation.comparison import make_policy

    tracks = []
    seed = config["seed"] + episode
    for spec, label in policies:
        env = make_env(config)
        try:
            policy = make_policy(spec, env, config, registry)
            _, info = env.reset(seed=seed)
            if "positions" not in info or "headings" not in info:
                raise ValueError(f"{config['env_id']} reports no positions / headings; cannot draw it")
            track = _Track(label, env.unwrapped.scenario, info["positions"], info["headings"], info["goals"])
            row, _ = run_episode(policy, env, seed, on_step=track.on_step)
        finally:
            env.close()
        result = "reached the goals" if row["success"] else (row["error"] or row["end"] or "failed")
        track.outcome = f"{result}, {row['steps']} steps, travel {row['travel']:.1f}"
        tracks.append(track)
    return tracks


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: a fixed bitmap font
        return ImageFont.load_default()


def frames(tracks: Sequence[_Track], heading: str, panel_px: int = PANEL_PX) -> Iterator[np.ndarray]:
    """The video's frames, one per step of the longest episode: ``(H, W, 3)`` uint8 arrays."""
    from PIL import Image, ImageDraw

    from stressbot_gym.render.raster import RasterRenderer

    cols = min(MAX_COLUMNS, len(tracks))
    rows = math.ceil(len(tracks) / cols)
    width, height = cols * panel_px, BAR_PX + rows * (BAR_PX + panel_px)
    renderers = [RasterRenderer(t.scenario, panel_px) for t in tracks]
    trails = [deque(maxlen=max(t.scenario.trail_length, 1)) for t in tracks]
    font, small = _font(16), _font(13)
    n_steps = max(len(t) for t in tracks)
    for step in range(n_steps):
        canvas = Image.new("RGB", (width, height), (255, 255, 255))
        draw = ImageDraw.Draw(canvas)
        draw.text((8, 7), f"{heading}   step {step}", fill=(0, 0, 0), font=font)
        for k, (track, renderer, trail) in enumerate(zip(tracks, renderers, trails, strict=True)):
            t = min(step, len(track) - 1)
            if step < len(track):
                trail.append(track.positions[t])
            img = renderer.draw(track.positions[t], track.headings[t], track.goals, trail)
            x, y = (k % cols) * panel_px, BAR_PX + (k // cols) * (BAR_PX + panel_px)
            canvas.paste(Image.fromarray(img), (x, y + BAR_PX))
            if step >= len(track) - 1:
                status = track.outcome
            elif track.actions[t + 1] is not None and isinstance(track.actions[t + 1], tuple):
                g, u = track.actions[t + 1]
                status = f"next: group G{int(g) + 1}, u = {float(u):.2f}"
            else:
                status = ""
            draw.rectangle([x, y, x + panel_px - 1, y + BAR_PX - 1], fill=(235, 235, 235))
            draw.text((x + 6, y + 1), track.label, fill=(0, 0, 0), font=small)
            draw.text((x + 6, y + 16), status, fill=(60, 60, 60), font=small)
        yield np.asarray(canvas)


def write_video(frame_iter: Iterator[np.ndarray], path: Path, fmt: str, fps: int = DEFAULT_FPS) -> Path:
    """Write ``frame_iter`` to ``path`` (streamed: one frame in memory at a time, for MP4)."""
    check_writer(fmt)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")  # ffmpeg picks the container by the suffix
    reserve(tmp)  # listed in the folder's manifest, and no link in its place: ffmpeg writes it itself
    if fmt == "mp4":
        import imageio.v2 as imageio

        with imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", quality=7,
                                macro_block_size=16, ffmpeg_log_level="error") as writer:  # fmt: skip
            for frame in frame_iter:
                writer.append_data(frame)
    else:
        from PIL import Image

        first = Image.fromarray(next(frame_iter))
        rest = (Image.fromarray(f) for f in frame_iter)
        first.save(tmp, format="GIF", save_all=True, append_images=rest, duration=round(1000 / fps), loop=0)
    replace_path(tmp, path)  # whole or not at all
    return path


def record_video(
    config: dict[str, Any],
    policies: Sequence[tuple[str, str]],
    episode: int,
    registry: PolicySource,
    out: Path,
    fmt: str = "mp4",
    fps: int = DEFAULT_FPS,
) -> Path:
    """Replay episode ``episode`` of every policy and write ``out/video_episode<N>.<fmt>``."""
    tracks = replay(config, policies, episode, registry)
    heading = f"{config['env_id']}   episode {episode} (seed {config['seed'] + episode})"
    return write_video(frames(tracks, heading), Path(out) / video_name(episode, fmt), fmt, fps)
