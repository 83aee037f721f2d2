"""A correct textbook agent, for the benchmarks (checkup_rules.py, full_grades.py).

The solution's network (Dense 128 relu, softmax, Adam 0.01, sparse
cross-entropy, integer labels) trained the textbook way: one ``model.fit``
epoch of batch 32 per iteration, no early stop of its own. It learns more
slowly than the solution (four full-batch ``train_on_batch`` steps per
iteration). A file that stands alone, so that the grader can grade it:
``python -m grader benchmarks/textbook_agent.py``.
"""

import gymnasium as gym
import keras
import numpy as np


class Agent:
    hidden_units: int = 128
    learning_rate: float = 0.01

    def __init__(self, env):
        self.env = env
        self.observations = int(env.observation_space.shape[0])
        self.actions = int(env.action_space.n)
        self.model = self.generate_model(num_input_dim=self.observations, num_output_dim=self.actions)

    def generate_model(self, num_input_dim, num_output_dim):
        model = keras.Sequential([
            keras.Input(shape=(num_input_dim,)),
            keras.layers.Dense(self.hidden_units, activation="relu"),
            keras.layers.Dense(num_output_dim, activation="softmax"),
        ])
        model.compile(optimizer=keras.optimizers.Adam(learning_rate=self.learning_rate),
                      loss="sparse_categorical_crossentropy")
        return model

    def get_action(self, observation):
        batch = np.asarray(observation, dtype=np.float32).reshape(1, -1)
        probabilities = np.asarray(self.model.predict_on_batch(batch)[0], dtype=np.float64)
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
                total += float(reward)
                observation = next_observation
                if terminated or truncated:
                    break
            rewards.append(total)
            episodes.append(steps)
        return rewards, episodes

    def filter_episodes(self, rewards, episodes, percentile):
        reward_bound = float(np.percentile(rewards, percentile))
        x_train, y_train = [], []
        for reward, steps in zip(rewards, episodes):
            if reward >= reward_bound:
                x_train.extend(observation for observation, _action in steps)
                y_train.extend(action for _observation, action in steps)
        x_train = np.asarray(x_train, dtype=np.float32).reshape(-1, self.observations)
        return x_train, np.asarray(y_train, dtype=np.int64), reward_bound

    def train(self, percentile, num_iterations, num_episodes):
        reward_means, reward_bounds = [], []
        for _ in range(num_iterations):
            rewards, episodes = self.get_samples(num_episodes)
            x_train, y_train, reward_bound = self.filter_episodes(rewards, episodes, percentile)
            self.model.fit(x_train, y_train, epochs=1, batch_size=32, verbose=0)
            reward_means.append(float(np.mean(rewards)))
            reward_bounds.append(reward_bound)
        return reward_means, reward_bounds

    def play(self, num_episodes, render=False):
        rewards = []
        for _ in range(num_episodes):
            observation, _info = self.env.reset()
            total = 0.0
            while True:
                observation, reward, terminated, truncated, _info = self.env.step(self.get_action(observation))
                total += float(reward)
                if terminated or truncated:
                    break
            rewards.append(total)
        return rewards


if __name__ == "__main__":
    agent = Agent(gym.make("CartPole-v0"))
    print(agent.train(percentile=70, num_iterations=50, num_episodes=16)[0][-1])
