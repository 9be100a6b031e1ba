"""``edgefollow render``: a GIF of any controller on any task (PyBullet camera, or the model's top view)."""

from __future__ import annotations

import argparse
import pathlib
import sys
from typing import Any

import gymnasium as gym
import numpy as np
from edgefollow.envs import ENV_ID_OF_TASK
from edgefollow.envs.config import BACKENDS, EnvConfig
from edgefollow.envs.tasks import TASK_NAMES
from edgefollow.evaluation.commands import USAGE_ERROR, check_saved_model
from edgefollow.evaluation.controllers import check_controller_spec, load_controller

from edgefollow.arguments import int_at_least, output_file
from edgefollow.atomic import atomic_path

#: One frame every this many control periods (35 Hz / 5 = 7 frames per second of robot time).
FRAME_EVERY = 5
#: GIF frame duration (ms): real time at FRAME_EVERY periods of 28 ms per frame.
FRAME_DURATION_MS = 140


def rollout_frames(
    controller: str, task: str, backend: str, speed: float, seed: int, frame_every: int = FRAME_EVERY
) -> tuple[list[np.ndarray], dict[str, Any]]:
    """Frames (H, W, 3 uint8) of one episode and its last ``info``."""
    env = gym.make(ENV_ID_OF_TASK[task], backend=backend, tangential_speed=speed, render_mode="rgb_array")
    try:
        policy = load_controller(controller, env)
        obs, info = env.reset(seed=seed)
        frames: list[np.ndarray] = [np.asarray(env.render())]
        k, start = 0, True
        while True:
            action, _ = policy.predict(obs, episode_start=np.array([start]), deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            k, start = k + 1, False
            if k % frame_every == 0 or terminated or truncated:
                frames.append(np.asarray(env.render()))
            if terminated or truncated:
                return frames, info
    finally:
        env.close()


def save_gif(frames: list[np.ndarray], path: pathlib.Path, duration_ms: int = FRAME_DURATION_MS) -> None:
    """Write ``frames`` as an animated GIF (Pillow)."""
    from PIL import Image

    if not frames:
        raise ValueError("frames: expected at least one frame, got none")
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    with atomic_path(path) as temp:
        images[0].save(temp, format="GIF", save_all=True, append_images=images[1:], duration=duration_ms, loop=0)


def register(subparsers: Any) -> None:
    """Add the ``render`` subcommand."""
    parser = subparsers.add_parser("render", help="render an episode of a controller to a GIF")
    parser.add_argument(
        "--controller",
        required=True,
        help="registry name, run folder, .zip or module:factory (the module: working directory first)",
    )
    parser.add_argument("--task", choices=TASK_NAMES, default="curved")
    parser.add_argument("--backend", choices=BACKENDS, default="pybullet")
    parser.add_argument("--speed", type=float, default=0.020, help="tangential speed in m/s (default 0.020)")
    parser.add_argument("--seed", type=int_at_least(0, "seed"), default=0)
    parser.add_argument("--out", type=output_file(".gif"), default=pathlib.Path("run.gif"), help="GIF path")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Roll out, save the GIF, print the episode's outcome."""
    try:
        check_controller_spec(args.controller)
        EnvConfig.from_kwargs({"backend": args.backend, "tangential_speed": args.speed})
        check_saved_model(args.controller, EnvConfig().preview_steps)
    except ValueError as exc:
        print(f"edgefollow render: {exc}", file=sys.stderr)
        return USAGE_ERROR
    frames, info = rollout_frames(args.controller, args.task, args.backend, args.speed, args.seed)
    save_gif(frames, args.out)
    print(
        f"{args.controller} on {args.task} ({args.backend}, {args.speed * 1e3:g} mm/s, seed {args.seed}): "
        f"{info['termination_reason'] or 'time out'}; {len(frames)} frames -> {args.out}"
    )
    return 0
