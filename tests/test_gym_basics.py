"""Lectorial 5.1's demos run headless, print the env's real values and record real GIFs."""

from __future__ import annotations

import contextlib
import io
import math

import numpy as np
import pytest

import gym_basics
from gym_basics import make_env


def run(*arguments: str) -> tuple[int, str, str]:
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = gym_basics.main(list(arguments))
    return code, stdout.getvalue(), stderr.getvalue()


@pytest.fixture(autouse=True)
def headless(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")


@pytest.fixture
def unpaced(monkeypatch):
    """A window's frames at as many per second as can be drawn: a human-mode env waits for its render_fps (50
    for CartPole) at every step, so 300 steps take 6 s of waiting and show nothing more (the dummy SDL driver
    draws nowhere)."""
    from gymnasium.envs.classic_control.cartpole import CartPoleEnv

    monkeypatch.setitem(CartPoleEnv.metadata, "render_fps", 100_000)


def gif_timeline(path) -> tuple[int, int, tuple[int, int]]:
    """Frames stored, total duration in ms, and image size of a GIF."""
    from PIL import Image

    with Image.open(path) as image:
        durations = []
        for index in range(image.n_frames):
            image.seek(index)
            durations.append(image.info["duration"])
        return image.n_frames, sum(durations), image.size


def test_random_resets_and_counts_episodes(unpaced):
    code, output, _ = run("random", "--timesteps", "300", "--seed", "3")
    assert code == 0
    ended = [line for line in output.splitlines() if line.startswith("Episode ")]
    assert len(ended) >= 5  # random CartPole episodes last ~22 steps: many resets in 300 steps
    assert f"300 timesteps: {len(ended)} episodes ended" in output


def test_a_recorded_gif_has_one_frame_per_timestep(tmp_path):
    path = tmp_path / "random.gif"
    code, output, _ = run("random", "--timesteps", "60", "--seed", "1", "--record", str(path))
    assert code == 0 and "Wrote 60 frames" in output
    frames, duration, size = gif_timeline(path)
    fps = make_env().metadata["render_fps"]
    # Pillow merges identical consecutive frames (sub-pixel moves) and adds up their
    # durations, so the timeline, not the stored count, shows every timestep.
    assert duration == 60 * round(1000 / fps)
    assert 30 <= frames <= 60
    assert size == (600, 400)


def test_the_gif_shows_the_cart(tmp_path):
    from PIL import Image

    path = tmp_path / "loop.gif"
    assert run("loop", "--episodes", "1", "--seed", "2", "--record", str(path))[0] == 0
    with Image.open(path) as image:
        pixels = np.asarray(image.convert("RGB"))
    dark = (pixels.sum(axis=2) < 100).mean()
    assert 0.001 < dark < 0.2  # the black cart on a white background, not a blank frame


def test_loop_prints_every_observation_and_the_episode_length(unpaced):
    code, output, _ = run("loop", "--episodes", "20", "--seed", "4")
    assert code == 0
    finished = [line for line in output.splitlines() if line.startswith("Episode finished after")]
    assert len(finished) == 20
    observations = [line for line in output.splitlines() if line.startswith("[")]
    assert len(observations) == sum(int(line.split()[3]) for line in finished)


def test_spaces_match_the_env():
    code, output, _ = run("spaces")
    assert code == 0
    env = make_env()
    cartpole = env.unwrapped
    high = env.observation_space.high
    assert f"±{high[0]:g}" in output and f"±{cartpole.x_threshold:g}" in output
    assert f"±{math.degrees(high[2]):.1f}°" in output
    assert f"±{math.degrees(cartpole.theta_threshold_radians):.1f}°" in output
    assert "uniform in ±0.05" in output
    assert f"or {env.spec.max_episode_steps} steps (truncated)" in output
    assert f"at least {env.spec.reward_threshold:g} over 100" in output
    assert "Discrete(2)" in output


def test_keyboard_play_drives_cartpole_with_the_arrow_keys(monkeypatch):
    """The real gymnasium.utils.play loop under SDL's dummy driver, fed scripted key events."""
    import pygame

    def key(kind, code):
        return pygame.event.Event(kind, key=code)

    # One list of events per frame of play's loop: hold left for two steps, then right, then quit.
    script = iter([[key(pygame.KEYDOWN, pygame.K_LEFT)], [], [key(pygame.KEYUP, pygame.K_LEFT),
                   key(pygame.KEYDOWN, pygame.K_RIGHT)], [pygame.event.Event(pygame.QUIT)]])
    real_get = pygame.event.get

    def scripted_get(*arguments, **keywords):
        real_get(*arguments, **keywords)  # the window's own events, dropped
        return next(script, [pygame.event.Event(pygame.QUIT)])

    monkeypatch.setattr(pygame.event, "get", scripted_get)
    actions = []
    gym_basics.demo_play("cartpole", callback=lambda _before, _after, action, *_rest: actions.append(action))
    assert actions == [0, 0, 1]  # left arrow: push left; right arrow: push right


def test_play_without_a_display_says_what_to_do(monkeypatch):
    monkeypatch.delenv("SDL_VIDEODRIVER")
    code, output, _ = run("play")
    assert code == 0 and "no display was found" in output


def test_atari_games_without_ale_py_say_what_to_install(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ale(name, *arguments, **keywords):
        if name == "ale_py":
            raise ImportError("No module named 'ale_py'")
        return real_import(name, *arguments, **keywords)

    monkeypatch.setattr(builtins, "__import__", no_ale)
    code, output, _ = run("play", "pong")
    assert code == 0 and "pip install ale-py" in output


def test_ctrl_c_ends_cleanly(monkeypatch):
    def interrupted(*_arguments):
        raise KeyboardInterrupt

    monkeypatch.setattr(gym_basics, "demo_random", interrupted)
    code, output, errors = run("random")
    assert code == 130 and "Stopped (Ctrl-C)" in output and "Traceback" not in errors


@pytest.mark.parametrize("arguments", [["bogus"], [], ["random", "--timesteps", "0"]], ids=["unknown", "none", "zero"])
def test_bad_arguments_get_one_line_and_the_sub_commands(arguments):
    code, _output, errors = run(*arguments)
    assert code == 2
    assert "random" in errors and "spaces" in errors and "error" in errors


@pytest.mark.parametrize("game", ["pong", "alien", "assault-ram"])
def test_the_slides_atari_games_play_with_ale_py(monkeypatch, game):
    """Runs where the optional ale-py is installed; CI has only the core requirements."""
    pytest.importorskip("ale_py")
    import pygame

    frames = iter(range(1000))
    real_get = pygame.event.get

    def quit_after_five_frames(*arguments, **keywords):
        real_get(*arguments, **keywords)
        return [pygame.event.Event(pygame.QUIT)] if next(frames) >= 5 else []

    monkeypatch.setattr(pygame.event, "get", quit_after_five_frames)
    steps = []
    gym_basics.demo_play(game, callback=lambda *transition: steps.append(transition[2]))
    assert len(steps) == 5  # the game's own key map; no key pressed: its no-op action
