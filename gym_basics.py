"""Lectorial 5.1 on the machine: the gym basics, on the gymnasium API.

    python gym_basics.py random            # CartPole-v0, 1000 random timesteps, in a window
    python gym_basics.py loop              # the agent-environment loop, 20 episodes, printed
    python gym_basics.py spaces            # what every number of CartPole's spaces means
    python gym_basics.py play              # play CartPole yourself: left/right arrow keys
    python gym_basics.py play pong         # the slides' Atari games (needs: pip install ale-py)
    python gym_basics.py random --record random.gif   # no display? frames go to a GIF

Every figure printed is read from the env, not copied from the slides.

This file is handed out and runs alone, so it keeps its own copies of the
kit's GIF writer and display probe (``save_gif``, ``display_available``: the
same text as ``kitcore/frames.py`` and ``kitcore/display.py``, which
``tests/unit/test_architecture.py`` compares), and nothing imports it.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings

# pygame (behind rendering) opens an audio device it never uses here; without one it complains.
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

ENV_ID = "CartPole-v0"
"""The lectorial's CartPole: episodes of at most 200 steps, solved at an average of 195."""
# gymnasium warns that v0 is out of date (v1 runs 500 steps); the lectorial uses
# v0 on purpose, so this one warning is silenced and every other stays visible.
warnings.filterwarnings("ignore", message=r".*CartPole-v0 is out of date.*")

GAMES = {
    # name: (env id, keyword arguments, zoom) -- the slides' Pong, Alien and Assault (RAM observations)
    "cartpole": (ENV_ID, {}, 1.0),
    "pong": ("ALE/Pong-v5", {}, 3.0),
    "alien": ("ALE/Alien-v5", {}, 3.0),
    "assault-ram": ("ALE/Assault-v5", {"obs_type": "ram"}, 3.0),
}
CARTPOLE_KEYS = {"left arrow or a": 0, "right arrow or d": 1}


def make_env(env_id: str = ENV_ID, **kwargs) -> gym.Env:
    """``gymnasium.make(env_id, **kwargs)``: the kit's CartPole unless told otherwise."""
    return gym.make(env_id, **kwargs)


def save_gif(frames, path: str, fps: int) -> int:
    """Write rgb_array frames as one looping GIF (Pillow, which matplotlib brings); returns the count."""
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return len(images)


def display_available() -> bool:
    """A window can open: SDL's dummy driver (off-screen, as headless tests run pygame), a display on Linux,
    or another desktop OS."""
    if os.environ.get("SDL_VIDEODRIVER") == "dummy":
        return True  # the tests' headless SDL
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


class GifRecorder:
    """Collects rgb_array frames and writes them as one GIF (Pillow comes with matplotlib)."""

    def __init__(self, path: str, fps: int):
        self.path = path
        self.fps = fps
        self.frames: list[np.ndarray] = []

    def add(self, frame: np.ndarray | None) -> None:
        if frame is not None:
            self.frames.append(np.asarray(frame, dtype=np.uint8))

    def save(self) -> None:
        if self.frames:
            print(f"Wrote {save_gif(self.frames, self.path, self.fps)} frames to {self.path}")


def rendering_env(record: str | None) -> tuple[gym.Env, GifRecorder | None]:
    """A window when there is a display, else (or with --record) frames for a GIF."""
    if record:
        # Frames drawn off-screen need no window system: SDL's dummy video driver.
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        env = make_env(render_mode="rgb_array")
        return env, GifRecorder(record, env.metadata.get("render_fps", 50))
    if not display_available():
        print("No display found: running without a window (add --record demo.gif to see the frames).")
        return make_env(), None
    return make_env(render_mode="human"), None


def demo_random(timesteps: int, record: str | None, seed: int | None) -> None:
    """The slides' first demo, with the reset it lacks: an ended episode is reset, and counted."""
    env, recorder = rendering_env(record)
    try:
        env.reset(seed=seed)
        env.action_space.seed(seed)
        ended, length = 0, 0
        for _ in range(timesteps):
            _observation, _reward, terminated, truncated, _info = env.step(env.action_space.sample())
            length += 1
            if recorder:
                recorder.add(env.render())
            if terminated or truncated:
                ended += 1
                print(f"Episode {ended} ended after {length} timesteps "
                      f"({'the pole fell or the cart left the track' if terminated else 'the time limit'})")
                env.reset()  # the slides' version never resets: it keeps stepping a fallen pole
                length = 0
        running = f", and episode {ended + 1} was running ({length} timesteps)" if length else ""
        print(f"{timesteps} timesteps: {ended} episodes ended{running}")
    finally:
        env.close()
        if recorder:
            recorder.save()


def demo_loop(episodes: int, record: str | None, seed: int | None) -> None:
    """The agent-environment loop: each timestep the agent acts, the env answers."""
    env, recorder = rendering_env(record)
    try:
        np.set_printoptions(precision=4, suppress=True)
        env.action_space.seed(seed)
        for episode in range(episodes):
            # gymnasium: reset() returns (observation, info); old gym returned the observation alone.
            observation, _info = env.reset(seed=seed if episode == 0 else None)
            timestep = 0
            while True:  # not range(100): CartPole-v0 episodes last up to 200 steps
                print(observation)
                action = env.action_space.sample()
                # gymnasium: five values; old gym's "done" is split into terminated and truncated.
                observation, _reward, terminated, truncated, _info = env.step(action)
                timestep += 1
                if recorder:
                    recorder.add(env.render())
                if terminated or truncated:
                    print(f"Episode finished after {timestep} timesteps")
                    break
    finally:
        env.close()
        if recorder:
            recorder.save()


def spaces_text() -> str:
    """CartPole-v0's spaces and what each number means, all read from the env."""
    env = make_env()
    cartpole = env.unwrapped
    high, low = env.observation_space.high, env.observation_space.low
    position_limit = cartpole.x_threshold
    angle_limit = cartpole.theta_threshold_radians
    _observation, _info = env.reset(seed=0)
    starts = np.array([env.reset(seed=seed)[0] for seed in range(2000)])
    start_bound = float(np.abs(starts).max())
    start_bound_rounded = math.ceil(start_bound * 100) / 100
    lines = [
        f"env.action_space       = {env.action_space}",
        f"env.observation_space  = {env.observation_space}",
        f"env.observation_space.high = {np.array2string(high, precision=4)}",
        f"env.observation_space.low  = {np.array2string(low, precision=4)}",
        "",
        f"{'#':<3}{'observation':<24}{'space bound':>14}{'episode ends at':>18}",
        f"{0:<3}{'cart position':<24}{f'±{high[0]:g}':>14}{f'±{position_limit:g}':>18}",
        f"{1:<3}{'cart velocity':<24}{'±inf' if np.isinf(high[1]) else f'±{high[1]:g}':>14}{'-':>18}",
        f"{2:<3}{'pole angle (rad)':<24}{f'±{high[2]:.4f}':>14}{f'±{angle_limit:.4f}':>18}",
        f"{'':<3}{'pole angle (degrees)':<24}{f'±{math.degrees(high[2]):.1f}°':>14}{f'±{math.degrees(angle_limit):.1f}°':>18}",
        f"{3:<3}{'pole angular velocity':<24}{'±inf' if np.isinf(high[3]) else f'±{high[3]:g}':>14}{'-':>18}",
        "",
        f"{'#':<3}action",
        f"{0:<3}push the cart to the left",
        f"{1:<3}push the cart to the right",
        "",
        "reward: +1 for every step taken, the last one included",
        f"start: every observation uniform in ±{start_bound_rounded:g} (largest of 2000 starts: {start_bound:.4f})",
        f"end: |pole angle| > {math.degrees(angle_limit):.0f}° or |cart position| > {position_limit:g} (terminated), "
        f"or {env.spec.max_episode_steps} steps (truncated)",
        f"solved: an average reward of at least {env.spec.reward_threshold:g} over 100 consecutive episodes",
        "The space's bounds are twice the ending limits, so an observation just past the end still fits in the space.",
    ]
    env.close()
    return "\n".join(lines)


def cartpole_keys_to_action() -> dict[tuple[int, ...], int]:
    """CartPole has no key map of its own: the arrow keys (and a/d) push the cart."""
    import pygame

    return {(pygame.K_LEFT,): 0, (ord("a"),): 0, (pygame.K_RIGHT,): 1, (ord("d"),): 1}


def make_game(name: str) -> tuple[gym.Env, dict | None, float]:
    """The env of a game, its key map (None: the game's own), and its zoom."""
    env_id, keywords, zoom = GAMES[name]
    if env_id.startswith("ALE/"):
        import ale_py  # noqa: F401  (the optional package; raises ImportError when missing)

        gym.register_envs(ale_py)
        return gym.make(env_id, render_mode="rgb_array", **keywords), None, zoom
    return make_env(env_id, render_mode="rgb_array"), cartpole_keys_to_action(), zoom


def demo_play(name: str, callback=None) -> None:
    """Play a game yourself with gymnasium.utils.play, at the env's own frame rate."""
    if not display_available():
        print("play needs a window, and no display was found: run it on a desktop "
              "(the other demos work here with --record demo.gif).")
        return
    try:
        env, keys_to_action, zoom = make_game(name)
    except ImportError:
        print(f"{name} needs the optional Atari package: pip install ale-py")
        return
    from gymnasium.utils.play import play

    if keys_to_action is None:
        keys = "the game's own keys (arrows, space to fire)"
    else:
        keys = ", ".join(f"{key} = {'left' if action == 0 else 'right'}" for key, action in CARTPOLE_KEYS.items())
    print(f"Playing {env.spec.id}: {keys}; close the window or press Ctrl-C to stop.")
    fps = env.metadata.get("render_fps", 30)
    try:
        # wait_on_player: CartPole only moves while you hold a key, so you can think between pushes.
        play(env, keys_to_action=keys_to_action, fps=fps, zoom=zoom, callback=callback,
             wait_on_player=keys_to_action is not None, noop=0)
    finally:
        env.close()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python gym_basics.py", description="Lectorial 5.1's gym demos, on gymnasium.")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND",
                                     help="random | loop | spaces | play")
    random_parser = commands.add_parser("random", help="CartPole-v0 for 1000 random timesteps, rendered")
    random_parser.add_argument("--timesteps", type=int, default=1000)
    loop_parser = commands.add_parser("loop", help="the agent-environment loop, printed")
    loop_parser.add_argument("--episodes", type=int, default=20)
    for sub_parser in (random_parser, loop_parser):
        sub_parser.add_argument("--record", metavar="PATH", help="write the frames to this GIF instead of a window")
        sub_parser.add_argument("--seed", type=int, default=None, help="seed the env for a repeatable run")
    commands.add_parser("spaces", help="what every number of CartPole's spaces means")
    play_parser = commands.add_parser("play", help="play a game with the keyboard")
    play_parser.add_argument("game", nargs="?", default="cartpole", choices=sorted(GAMES))
    return parser


SUB_COMMANDS = "sub-commands: random, loop, spaces, play (python gym_basics.py COMMAND --help)"


def usage_error(message: str) -> int:
    print(f"python gym_basics.py: error: {message}\n{SUB_COMMANDS}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        arguments = parser.parse_args(argv)
    except SystemExit as exit_request:  # argparse printed its usage and one-line error
        if exit_request.code:
            print(SUB_COMMANDS, file=sys.stderr)
        return int(exit_request.code or 0)
    if arguments.command is None:
        return usage_error("name a sub-command")
    for name in ("timesteps", "episodes"):
        if getattr(arguments, name, 1) < 1:
            return usage_error(f"--{name} must be a positive integer")
    try:
        if arguments.command == "random":
            demo_random(arguments.timesteps, arguments.record, arguments.seed)
        elif arguments.command == "loop":
            demo_loop(arguments.episodes, arguments.record, arguments.seed)
        elif arguments.command == "spaces":
            print(spaces_text())
        else:
            demo_play(arguments.game)
    except KeyboardInterrupt:
        print("\nStopped (Ctrl-C); the env is closed.")
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
