"""The lecturer's live run of an agent class: train, evaluate, plot, save or load, film, play.

``python agent_solution.py`` hands its ``Agent`` class to
``teaching.command_line``, which calls ``run`` here. The agent is trained by
its own ``train()``, with the episodes of each iteration played in lockstep
(``teaching.lockstep``), then evaluated over 100 fresh episodes against the
env's threshold.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import time

import gymnasium as gym
import keras
import numpy as np

from kitcore.display import display_available, offscreen
from kitcore.envs import make_env
from kitcore.frames import save_gif
from kitcore.plots import plot_learning_curve
from teaching.lockstep import live_agent_class, play_in_lockstep
from teaching.settings import Settings, agent_settings


class ModelFileError(Exception):
    """A --load file that is missing, unreadable, or made for another env."""


def load_model_for(path: str, agent) -> keras.Model:
    """The model saved at path, if it fits the agent's env; else ModelFileError saying why."""
    try:
        model = keras.models.load_model(path)
    except Exception as error:  # Keras raises many kinds for a damaged file
        first_line = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ModelFileError(f"could not read {path} as a Keras model ({first_line[:200]})") from error
    expected = ((None, agent.observations), (None, agent.actions))
    found = (tuple(model.input_shape), tuple(model.output_shape))
    if found != expected:
        raise ModelFileError(
            f"{path} holds a model for {found[0][-1]} observations and {found[1][-1]} actions; this env has "
            f"{agent.observations} and {agent.actions} (was it saved for another env?)")
    return model


def new_agent(agent_class: type, settings: Settings, vector_env=None):
    """An agent of ``agent_class`` with the run's settings (a subclass: the class itself is left as it is)."""
    return live_agent_class(agent_class, **settings.agent)(make_env(settings.env), vector_env)


def train_agent(agent_class: type, settings: Settings, max_seconds: float | None = None, quiet: bool = False):
    """A fresh agent trained as the settings say; returns it, the curve and the seconds.

    With max_seconds, training runs in chunks of 5 iterations and stops after
    the chunk that passes the time cap, so a setting that never solves costs
    a bounded time.
    """
    keras.utils.set_random_seed(settings.seed)  # seeds Python, NumPy and TensorFlow
    # The batch's episodes run side by side on a vector env, one network call
    # per time step for all of them (teaching/lockstep.py).
    training_env = gym.make_vec(settings.env, num_envs=settings.episodes)
    training_env.reset(seed=settings.seed)
    agent = new_agent(agent_class, settings, training_env)
    reward_means, reward_bounds = [], []
    start = time.perf_counter()
    chunk = settings.iterations if max_seconds is None else 5
    with contextlib.redirect_stdout(io.StringIO()) if quiet else contextlib.nullcontext():
        while len(reward_means) < settings.iterations:
            todo = min(chunk, settings.iterations - len(reward_means))
            means, bounds = agent.train(percentile=settings.percentile, num_iterations=todo,
                                        num_episodes=settings.episodes)
            reward_means += means
            reward_bounds += bounds
            stopped_early = len(means) < todo
            if stopped_early or (max_seconds is not None and time.perf_counter() - start > max_seconds):
                break
    seconds = time.perf_counter() - start
    training_env.close()
    agent.vector_env = None
    return agent, reward_means, reward_bounds, seconds


def evaluate(agent, env_id: str, episodes: int, seed: int) -> list[float]:
    """The solved criterion: consecutive fresh episodes, the same sampling policy, on envs seeded apart from training."""
    evaluation_env = gym.make_vec(env_id, num_envs=episodes)
    evaluation_env.reset(seed=seed + 1_000_000)
    rewards, _episodes = play_in_lockstep(agent, evaluation_env, episodes)
    evaluation_env.close()
    return rewards


def record_gif(agent, env_id: str, path: str, episodes: int = 1) -> int:
    """Film the agent playing, off-screen (gymnasium's RenderCollection keeps the frames)."""
    with offscreen():
        env = gym.wrappers.RenderCollection(make_env(env_id, render_mode="rgb_array"), reset_clean=False)
        env.reset(seed=0)
        training_env, agent.env = agent.env, env
        with contextlib.redirect_stdout(io.StringIO()):
            agent.play(episodes)
        agent.env = training_env
        frames = env.render()
        env.close()
    return save_gif(frames, path, env.metadata.get("render_fps", 50))


def described(settings: Settings, agent_class: type) -> list[str]:
    """The run's settings in words: the batch, then every setting of the agent as it trains (the class's own
    values, save those the run chose)."""
    chosen = agent_settings(agent_class) | settings.agent
    agent_words = ", ".join(f"{name.replace('_', ' ')} {value:g}" for name, value in chosen.items())
    return [f"{settings.env}: {settings.episodes} episodes per iteration, percentile {settings.percentile:g}",
            *([agent_words] if agent_words else [])]


def run(agent_class: type, settings: Settings) -> dict:
    """Train (or load), evaluate and play as the settings say; return the results."""
    threshold = gym.spec(settings.env).reward_threshold
    if settings.load:
        keras.utils.set_random_seed(settings.seed)
        agent = new_agent(agent_class, settings)
        agent.model = load_model_for(settings.load, agent)
        reward_means, reward_bounds, train_seconds = [], [], 0.0
        print(f"Loaded {settings.load}: no training")
    else:
        print("Training on " + "; ".join(described(settings, agent_class)))
        agent, reward_means, reward_bounds, train_seconds = train_agent(agent_class, settings)

    eval_rewards = evaluate(agent, settings.env, settings.eval_episodes, settings.seed)
    eval_mean = float(np.mean(eval_rewards))
    solved = threshold is not None and eval_mean >= threshold and settings.eval_episodes >= 100
    verdict = "solved" if solved else "not solved"
    print(f"Evaluation over {settings.eval_episodes} episodes: mean {eval_mean:.1f} "
          f"(min {min(eval_rewards):.0f}, max {max(eval_rewards):.0f}); threshold {threshold}: {verdict}")

    results = {
        "solved": bool(solved),
        "iterations": len(reward_means),
        "episodes": len(reward_means) * settings.episodes,
        "train_seconds": round(train_seconds, 3),
        "eval_mean": eval_mean,
        "eval_episodes": settings.eval_episodes,
    }
    if settings.json:
        with open(settings.json, "w", encoding="utf-8") as handle:
            json.dump(results, handle, indent=2)
        print(f"Results written to {settings.json}")
    if reward_means and not settings.no_plot:
        plot_learning_curve(settings.plot, reward_means, reward_bounds,
                            title="\n".join(described(settings, agent_class)), percentile=settings.percentile,
                            bar=threshold, evaluation=eval_mean, evaluation_episodes=settings.eval_episodes)
        print(f"Learning curve saved to {os.path.abspath(settings.plot)}")
    if settings.save:
        agent.model.save(settings.save)
        print(f"Trained model saved to {settings.save} (play it again: --load {settings.save})")
    if settings.gif:
        frames = record_gif(agent, settings.env, settings.gif)
        print(f"Recorded {frames} frames of the agent playing to {settings.gif}")

    if settings.no_render or settings.play_episodes < 1:
        pass
    elif not display_available():
        print("No display found: skipping the episodes in a window (use --gif PATH to record them instead).")
    else:
        window_env = make_env(settings.env, render_mode="human")
        agent.env = window_env
        agent.play(settings.play_episodes, render=True)
        window_env.close()
    return results
