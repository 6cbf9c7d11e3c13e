"""``marl render ENV``: run an env headless and dump its frames.

Writes ``frame_0000.png ...`` (one per step, the reset state first; stale
``frame_*.png`` of a longer earlier render in the same folder are removed), an
animated ``episode.gif`` and, when an ffmpeg writer is installed,
``episode.mp4`` into ``--out``. Agents act at random (seeded), or with
``--policy runs/NAME`` as the policy that run trained (on the run's env options).
"""

from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path

from marl.progress import tqdm

from envs import registry
from marl.app import options
from marl import render as rendering
from marl.app.training import load_run
from marl.files import check_folder_path
from marl.validation import check_integer_at_least
from policies.random_policy import RandomPolicy
from marl.warnings import MarlWarning


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("env", choices=sorted(registry.ENVS), help="which env to run")
    parser.add_argument("--steps", type=int, default=200, help="env steps to run (default 200)")
    parser.add_argument("--out", default="frames", help="output folder (default ./frames)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the env and the random actions")
    parser.add_argument("--fps", type=float, default=None, help="GIF/MP4 frame rate (default: the env's)")
    parser.add_argument("--no-mp4", action="store_true", help="skip the MP4 even if ffmpeg is available")
    parser.add_argument("--policy", default=None, metavar="RUN", help="act with the policy of a marl train run folder")
    # Every env's options are accepted; those of other envs are ignored.
    options.add_env_options(parser, registry.ENVS.values())


def run(args: argparse.Namespace) -> int:
    check_integer_at_least("--steps", args.steps, 1)
    if args.fps is not None and not (math.isfinite(args.fps) and 0 < args.fps <= 100):
        raise ValueError(f"--fps: must be a frame rate in (0, 100], got {args.fps}")
    check_integer_at_least("--seed", args.seed, 0)
    out = check_folder_path(args.out, "--out")
    entry = registry.get(args.env)
    policy = None
    options.refuse_other_envs_options(entry, registry.ENVS.values(), args)
    env_kwargs = options.env_kwargs(entry, args)
    if args.policy is not None:
        spec, policy = load_run(args.policy, "--policy")
        if spec.env != args.env:
            raise ValueError(f"--policy: {args.policy!r} was trained on {spec.env!r}, not {args.env!r}")
        env_kwargs = spec.env_kwargs
    else:
        options.check_env_kwargs(entry, env_kwargs)
    env = entry.parallel_env(render_mode="rgb_array", **env_kwargs)
    fps = args.fps or env.metadata["render_fps"]
    frames = []
    for i, frame in enumerate(record_episode(env, args.steps, args.seed, policy)):
        rendering.save_png(frame, out / f"frame_{i:04d}.png")  # written as they come
        frames.append(frame)
    _remove_stale_frames(out, len(frames))
    written = [rendering.save_gif(frames, out / "episode.gif", fps)]
    if not args.no_mp4 and rendering.mp4_available():
        try:
            written.append(rendering.save_mp4(frames, out / "episode.mp4", fps))
        except Exception as error:  # ffmpeg's failures are many; the PNGs and the GIF stand
            warnings.warn(f"episode.mp4 not written: {error}", MarlWarning, stacklevel=1)
    print(f"wrote {len(frames)} PNG frames and {', '.join(p.name for p in written)} to {out}/")
    return 0


def _remove_stale_frames(out: Path, count: int) -> None:
    """Delete ``frame_NNNN.png`` files a longer earlier render left beyond this one's ``count`` frames."""
    for path in out.glob("frame_*.png"):
        stem = path.stem.removeprefix("frame_")
        if stem.isdigit() and int(stem) >= count:
            path.unlink()


def record_episode(env, steps: int, seed: int, policy=None):
    """Yield the frames of ``steps`` env steps (the reset state first; resetting when an episode ends).

    Seeded random actions when no policy is given.
    """
    policy = policy or RandomPolicy(env, seed=seed)
    observations, _ = env.reset(seed=seed)
    yield env.render()
    for _ in tqdm(range(steps), desc=f"simulating {env.metadata['name']}", unit="step"):
        if not env.agents:
            observations, _ = env.reset()
        observations, *_ = env.step(policy.act(observations))
        yield env.render()
    env.close()
