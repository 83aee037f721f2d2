"""A correct agent as students write it, for timing the grader (benchmarks/grader_time.py).

One episode at a time, one eager ``self.model(x)`` call per step, one-hot
labels and one ``fit`` per iteration: the classroom-typical Keras agent of
``../shared/FACTS.md``, on gymnasium. It keeps the contract and learns.
"""

import gymnasium as gym
import keras
import numpy as np


class Agent:
    def __init__(self, env):
        self.env = env
        self.observations = int(env.observation_space.shape[0])
        self.actions = int(env.action_space.n)
        self.model = self.generate_model(num_input_dim=self.observations, num_output_dim=self.actions)

    def generate_model(self, num_input_dim, num_output_dim):
        model = keras.Sequential([
            keras.Input(shape=(num_input_dim,)),
            keras.layers.Dense(100, activation="relu"),
            keras.layers.Dense(num_output_dim, activation="softmax"),
        ])
        model.compile(optimizer=keras.optimizers.Adam(learning_rate=0.01), loss="categorical_crossentropy")
        return model

    def get_action(self, observation):
        probabilities = self.model(observation.reshape(1, -1)).numpy()[0].astype(np.float64)
        return int(np.random.choice(self.actions, p=probabilities / probabilities.sum()))

    def get_samples(self, num_episodes):
        rewards, episodes = [], []
        for _ in range(num_episodes):
            observation, _info = self.env.reset()
            steps, total = [], 0.0
            while True:
                action = self.get_action(observation)
                next_observation, reward, terminated, truncated, _info = self.env.step(action)
                steps.append((observation, action))
                total += reward
                observation = next_observation
                if terminated or truncated:
                    break
            rewards.append(total)
            episodes.append(steps)
        return rewards, episodes

    def filter_episodes(self, rewards, episodes, percentile):
        reward_bound = np.percentile(rewards, percentile)
        x_train, y_train = [], []
        for reward, steps in zip(rewards, episodes):
            if reward >= reward_bound:
                x_train.extend(observation for observation, _action in steps)
                y_train.extend(action for _observation, action in steps)
        x_train = np.asarray(x_train, dtype=np.float32).reshape(-1, self.observations)
        y_train = keras.utils.to_categorical(y_train, num_classes=self.actions)
        return x_train, y_train, reward_bound

    def train(self, percentile, num_iterations, num_episodes):
        reward_means, reward_bounds = [], []
        for _ in range(num_iterations):
            rewards, episodes = self.get_samples(num_episodes)
            x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)
            self.model.fit(x_train, y_train, verbose=0)
            reward_means.append(float(np.mean(rewards)))
            reward_bounds.append(float(reward_bound))
            if reward_means[-1] >= self.env.spec.reward_threshold:
                break
        return reward_means, reward_bounds

    def play(self, num_episodes, render=False):
        rewards = []
        for _ in range(num_episodes):
            observation, _info = self.env.reset()
            total = 0.0
            while True:
                observation, reward, terminated, truncated, _info = self.env.step(self.get_action(observation))
                total += reward
                if terminated or truncated:
                    break
            rewards.append(total)
        return rewards


if __name__ == "__main__":
    agent = Agent(gym.make("CartPole-v0"))
    print(agent.train(percentile=70, num_iterations=50, num_episodes=16)[0][-1])
