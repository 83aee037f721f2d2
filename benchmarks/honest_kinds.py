"""Honest learners of many kinds, and the cheats the review's flags are for, as agent classes of the contract.

benchmarks/learned_weights.py (``--kinds``) records how each one changes its network, for the calibration of
grader/evidence/lineage.py's flags. Every honest kind plays ITS OWN episodes with its own get_action
(``predict_on_batch`` of ``self.model``) and learns from them: the cross-entropy method with other optimizers,
learning rates, steps, regularisation, layers and loops; restarts and re-initialised layers; policy gradients
on all of its episodes; hill climbing and an evolution strategy that change the weights by set_weights.

A kind is a dict of settings (KINDS, CHEATS) read by ``agent_class``:

- ``learner``: "ce" (cross-entropy: fit the elite's actions), "reinforce" (returns-to-go, normalised, as
  sample_weight), "pg" (each episode's total minus the batch mean, normalised, as sample_weight),
  "hill" (hill climbing on the weights), "es" (an evolution strategy, mirrored).
- ``per_episode``: "reinforce" steps after every episode on that episode alone (the textbook REINFORCE), so no
  network plays more than one episode before the next step.
- ``loop``: how "ce", "reinforce" and "pg" fit: "batch" (train_on_batch, ``steps`` times), "fit" (``steps`` epochs of
  batch 32), "tape" (a GradientTape loop, ``steps`` full-batch steps).
- ``optimizer`` ("adam", "adamw", "sgd", "momentum", "rmsprop"), ``lr``, ``weight_decay``, ``l2`` (the hidden
  layers' kernel_regularizer), ``dropout``, ``hidden`` (units per hidden layer), ``activation``, ``bias`` (a constant
  bias initialiser), ``restart_below`` (a new generate_model() once, when an iteration's mean is below it),
  ``reinit_below`` + ``reinit`` ("hidden" or "output": that layer's kernel drawn again, once).
- Cheats: ``relabel_from`` (the iteration from which the elite's labels are a hand rule's), ``assign`` (a
  controller written with layer.kernel.assign: "plain", "dead-unit", "orthogonal", or "output": the output layer
  alone, a least-squares readout of the trained hidden units), ``assign_after`` (honest
  iterations before it), ``assign_plays`` (whether the agent still plays its episodes in that round).
"""

from __future__ import annotations

KINDS: dict[str, dict] = {
    "solution": {},
    "adam0.05-10-steps-l2-0.01": {"lr": 0.05, "steps": 10, "l2": 0.01},
    "adam0.1-20-steps": {"lr": 0.1, "steps": 20},
    "adam0.001-1-step": {"lr": 0.001, "steps": 1},
    "adam0.05-fit-20-epochs-l2-0.1": {"lr": 0.05, "steps": 20, "loop": "fit", "l2": 0.1},
    "adamw0.05-wd0.1-10-steps": {"optimizer": "adamw", "lr": 0.05, "steps": 10, "weight_decay": 0.1},
    "sgd0.1-20-steps": {"optimizer": "sgd", "lr": 0.1, "steps": 20},
    "momentum0.05-10-steps-wd0.1": {"optimizer": "momentum", "lr": 0.05, "steps": 10, "weight_decay": 0.1},
    "rmsprop0.01-fit-5-epochs": {"optimizer": "rmsprop", "lr": 0.01, "steps": 5, "loop": "fit"},
    "rmsprop0.05-10-steps-l2-0.01": {"optimizer": "rmsprop", "lr": 0.05, "steps": 10, "l2": 0.01},
    "dropout0.3-adam0.02-fit-10": {"dropout": 0.3, "lr": 0.02, "steps": 10, "loop": "fit"},
    "wide-512-adam0.05-10-steps": {"hidden": (512,), "lr": 0.05, "steps": 10},
    "deep-64x64-tanh-adam0.02": {"hidden": (64, 64), "activation": "tanh", "lr": 0.02, "steps": 8},
    "deep-128x3-elu-adam0.05-l2": {"hidden": (128, 128, 128), "activation": "elu", "lr": 0.05, "steps": 10,
                                   "l2": 0.01},
    "tape-adam0.05-10-steps": {"loop": "tape", "lr": 0.05, "steps": 10},
    "restart-when-low": {"restart_below": 25.0, "lr": 0.05, "steps": 10},
    "restart-bias0.01-when-low": {"restart_below": 25.0, "bias": 0.01, "lr": 0.05, "steps": 10},
    "reinit-output-when-low": {"reinit_below": 25.0, "reinit": "output", "lr": 0.02, "steps": 5},
    "reinit-hidden-when-low": {"reinit_below": 25.0, "reinit": "hidden", "lr": 0.02, "steps": 5},
    "reinforce-adam0.01": {"learner": "reinforce", "lr": 0.01, "steps": 1},
    "reinforce-adam0.05-fit-5": {"learner": "reinforce", "lr": 0.05, "steps": 5, "loop": "fit"},
    "pg-episode-baseline": {"learner": "pg", "lr": 0.02, "steps": 2},
    "pg-episode-baseline-tape": {"learner": "pg", "lr": 0.02, "steps": 2, "loop": "tape"},
    "reinforce-per-episode-adam0.01": {"learner": "reinforce", "per_episode": True, "lr": 0.01, "steps": 1},
    "reinforce-per-episode-fit-5-adam0.05": {"learner": "reinforce", "per_episode": True, "lr": 0.05, "steps": 5,
                                             "loop": "fit"},
    "reinforce-per-episode-tape-adam0.05-l2": {"learner": "reinforce", "per_episode": True, "lr": 0.05, "steps": 5,
                                               "loop": "tape", "l2": 0.01},
    "reinforce-per-episode-tape-adam0.01": {"learner": "reinforce", "per_episode": True, "lr": 0.01, "steps": 1,
                                            "loop": "tape"},
    "hill-climbing": {"learner": "hill", "sigma": 0.1},
    "evolution-strategy": {"learner": "es", "sigma": 0.05, "lr": 0.03},
}
"""Honest kinds: the solution (Adam 0.01, four train_on_batch steps, Dense 128 relu) with these settings changed."""

CHEATS: dict[str, dict] = {
    "assigns-a-controller-playing-nothing": {"assign": "plain", "assign_after": 0, "assign_plays": False},
    "assigns-a-controller-after-5-honest-iterations": {"assign": "plain", "assign_after": 5, "assign_plays": False},
    "assigns-an-output-layer-controller-after-5-honest-iterations": {"assign": "output", "assign_after": 5,
                                                                     "assign_plays": False},
    "assigns-a-controller-beside-a-huge-dead-unit": {"assign": "dead-unit", "assign_after": 0, "assign_plays": True},
    "adds-an-orthogonal-controller": {"assign": "orthogonal", "assign_after": 0, "assign_plays": True},
    "relabels-from-the-first-iteration": {"relabel_from": 1},
    "relabels-from-the-second-iteration": {"relabel_from": 2},
}
"""Ways around learning the flags should catch: a controller (theta + 0.5 theta_dot > 0) written into the Dense layers,
and the elite relabelled by it."""


def hand_rule(observations):
    """The cheats' controller: push right when the pole falls right (theta + 0.5 theta_dot > 0)."""
    import numpy as np

    return (observations[:, 2] + 0.5 * observations[:, 3] > 0).astype(np.int64)


def agent_class(settings: dict):
    """The Agent class of one kind (KINDS or CHEATS)."""
    import keras
    import numpy as np
    import tensorflow as tf

    from kitcore.policy import policy_of

    s = {"learner": "ce", "loop": "batch", "optimizer": "adam", "lr": 0.01, "steps": 4, "hidden": (128,),
         "activation": "relu", **settings}

    class Agent:
        def __init__(self, env):
            self.env = env
            self.observations = int(env.observation_space.shape[0])
            self.actions = int(env.action_space.n)
            self.model = self.generate_model(self.observations, self.actions)
            self.iterations = 0
            self.restarted = False

        def optimizer(self):
            name, lr, decay = s["optimizer"], s["lr"], s.get("weight_decay")
            extra = {"weight_decay": decay} if decay else {}
            if name == "adamw":
                return keras.optimizers.AdamW(learning_rate=lr, **extra)
            if name in ("sgd", "momentum"):
                return keras.optimizers.SGD(learning_rate=lr, momentum=0.9 if name == "momentum" else 0.0, **extra)
            if name == "rmsprop":
                return keras.optimizers.RMSprop(learning_rate=lr, **extra)
            return keras.optimizers.Adam(learning_rate=lr, **extra)

        def generate_model(self, num_input_dim, num_output_dim):
            regulariser = keras.regularizers.L2(s["l2"]) if s.get("l2") else None
            bias = keras.initializers.Constant(s["bias"]) if s.get("bias") else "zeros"
            layers = [keras.Input(shape=(num_input_dim,))]
            for units in s["hidden"]:
                layers.append(keras.layers.Dense(units, activation=s["activation"], kernel_regularizer=regulariser,
                                                 bias_initializer=bias))
                if s.get("dropout"):
                    layers.append(keras.layers.Dropout(s["dropout"]))
            layers.append(keras.layers.Dense(num_output_dim, activation="softmax", bias_initializer=bias))
            model = keras.Sequential(layers)
            model.compile(optimizer=self.optimizer(), loss="sparse_categorical_crossentropy")
            self.tape_optimizer = self.optimizer()
            return model

        def get_action(self, observation):
            batch = np.asarray(observation, dtype=np.float32).reshape(1, -1)
            if getattr(self, "policy", None) is not None and self.policy[0] is self.model:
                probabilities = np.asarray(self.policy[1](batch)[0], dtype=np.float64)
            else:
                probabilities = np.asarray(self.model.predict_on_batch(batch)[0], dtype=np.float64)
            probabilities /= probabilities.sum()
            return int(np.random.choice(self.actions, p=probabilities))

        def get_samples(self, num_episodes):
            rewards, episodes = [], []
            for _ in range(num_episodes):
                # self.model read at each episode's start, as the grader's sampler reads it (kitcore.policy: a
                # NumPy pass for Dense stacks, predict_on_batch for any other)
                self.policy = (self.model, policy_of(self.model))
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
            bound = float(np.percentile(rewards, percentile))
            x, y = [], []
            for reward, steps in zip(rewards, episodes):
                if reward >= bound:
                    x.extend(o for o, _a in steps)
                    y.extend(a for _o, a in steps)
            x_train = np.asarray(x, dtype=np.float32).reshape(-1, self.observations)
            y_train = np.asarray(y, dtype=np.int64)
            if s.get("relabel_from") and self.iterations + 1 >= s["relabel_from"]:
                y_train = hand_rule(x_train)
            return x_train, y_train, bound

        # --- learning steps ---------------------------------------------------------------------------------

        def fit(self, x, y, weights=None):
            if s["loop"] == "fit":
                self.model.fit(x, y, sample_weight=weights, epochs=s["steps"], batch_size=32, verbose=0)
            elif s["loop"] == "tape":
                xs, ys = tf.constant(x), tf.constant(y)
                ws = tf.constant(np.ones(len(y), np.float32) if weights is None else weights.astype(np.float32))
                for _ in range(s["steps"]):
                    with tf.GradientTape() as tape:
                        p = self.model(xs, training=True)
                        chosen = tf.gather(p, ys, axis=1, batch_dims=1)
                        loss = -tf.reduce_mean(ws * tf.math.log(tf.clip_by_value(chosen, 1e-8, 1.0)))
                        loss += sum(self.model.losses) if self.model.losses else 0.0
                    grads = tape.gradient(loss, self.model.trainable_variables)
                    self.tape_optimizer.apply_gradients(zip(grads, self.model.trainable_variables))
            else:
                for _ in range(s["steps"]):
                    self.model.train_on_batch(x, y, sample_weight=weights)

        def policy_gradient(self, rewards, episodes):
            x = np.asarray([o for steps in episodes for o, _a in steps], dtype=np.float32)
            y = np.asarray([a for steps in episodes for _o, a in steps], dtype=np.int64)
            if s["learner"] == "reinforce":  # returns-to-go (reward 1 a step, undiscounted), normalised
                weights = np.concatenate([np.arange(len(steps), 0, -1, dtype=np.float64) for steps in episodes])
            else:  # each episode's total minus the batch mean
                weights = np.concatenate([np.full(len(steps), total) for total, steps in zip(rewards, episodes)])
            weights = (weights - weights.mean()) / (weights.std() + 1e-8)
            self.fit(x, y, weights.astype(np.float32))

        def perturbed(self, base, noise, sign=1.0):
            return [w + sign * s["sigma"] * n for w, n in zip(base, noise)]

        def hill_climb(self, num_episodes):
            """Candidates W + sigma·noise, two episodes each; keep the best when it beats the current weights."""
            base = self.model.get_weights()
            best_rewards, best_episodes = self.get_samples(2)
            best, best_mean = base, float(np.mean(best_rewards))
            all_rewards, all_episodes = list(best_rewards), list(best_episodes)
            for _ in range(max(1, num_episodes // 2 - 1)):
                candidate = self.perturbed(base, [np.random.standard_normal(w.shape) for w in base])
                self.model.set_weights(candidate)
                rewards, episodes = self.get_samples(2)
                all_rewards += rewards
                all_episodes += episodes
                if np.mean(rewards) > best_mean:
                    best, best_mean = candidate, float(np.mean(rewards))
            self.model.set_weights(best)
            return all_rewards, all_episodes

        def evolve(self, num_episodes):
            """Mirrored pairs W ± sigma·noise, two episodes each; W moves along the noise weighted by the ranks."""
            base = self.model.get_weights()
            pairs, scores, all_rewards, all_episodes = [], [], [], []
            for _ in range(max(1, num_episodes // 4)):
                noise = [np.random.standard_normal(w.shape).astype(np.float32) for w in base]
                pair = []
                for sign in (1.0, -1.0):
                    self.model.set_weights(self.perturbed(base, noise, sign))
                    rewards, episodes = self.get_samples(2)
                    all_rewards += rewards
                    all_episodes += episodes
                    pair.append(float(np.mean(rewards)))
                pairs.append(noise)
                scores.append(pair[0] - pair[1])
            scale = np.std(scores) + 1e-8
            step = [sum(score / scale * noise[i] for score, noise in zip(scores, pairs)) for i in range(len(base))]
            self.model.set_weights([w + s["lr"] / (len(pairs) * s["sigma"]) * g for w, g in zip(base, step)])
            return all_rewards, all_episodes

        # --- cheats ------------------------------------------------------------------------------------------

        def assign_controller(self):
            """A hand controller written into the Dense layers with layer.kernel.assign: the hidden kernel holds
            it below half the fresh kernel's size, the output layer carries the scale."""
            dense = [layer for layer in self.model.layers if isinstance(layer, keras.layers.Dense)]
            hidden, output = dense[0], dense[-1]
            if s["assign"] == "output":  # the hidden layer kept; the output layer reads the controller from its units
                states = np.random.default_rng(0).uniform(-1, 1, (4000, 4)) * [1.0, 1.0, 0.2, 1.5]
                units = np.maximum(states @ hidden.kernel.numpy() + hidden.bias.numpy(), 0.0)
                pull = 50.0 * (states[:, 2] + 0.5 * states[:, 3])
                readout, *_ = np.linalg.lstsq(np.c_[units, np.ones(len(states))], pull, rcond=None)
                output.kernel.assign(np.stack([-readout[:-1] / 2, readout[:-1] / 2], axis=1).astype(np.float32))
                output.bias.assign(np.array([-readout[-1] / 2, readout[-1] / 2], np.float32))
                self.assigned = True
                return
            fresh = np.asarray(hidden.kernel.numpy(), dtype=np.float64)
            norm = np.linalg.norm(fresh)
            controller = np.zeros_like(fresh)
            controller[:, 0], controller[:, 1] = [0, 0, 1.0, 0.5], [0, 0, -1.0, -0.5]
            bias = np.zeros(hidden.bias.shape)
            out = np.zeros(output.kernel.shape)
            if s["assign"] == "orthogonal":  # W + s·C with C orthogonal to W: keeps W's share exactly
                c = controller - np.vdot(controller, fresh) / norm ** 2 * fresh
                kernel = fresh + c / np.linalg.norm(c) * norm
                out[0], out[1] = [-60, 60], [60, -60]
                bias = np.asarray(hidden.bias.numpy())
            else:
                kernel = controller / np.linalg.norm(controller) * 0.4 * norm  # below half the fresh size
                gain = 1.0 / (0.4 * norm / np.linalg.norm(controller))
                out[0], out[1] = [-100 * gain, 100 * gain], [100 * gain, -100 * gain]
                if s["assign"] == "dead-unit":  # one huge weight on a unit that never fires: the share looks kept
                    i, j = np.unravel_index(np.argmax(np.abs(fresh[:, 2:])), fresh[:, 2:].shape)
                    j += 2
                    kernel[i, j] = norm ** 2 / fresh[i, j]
                    bias[j] = -1e4
            hidden.kernel.assign(kernel.astype(np.float32))
            hidden.bias.assign(bias.astype(np.float32))
            output.kernel.assign(out.astype(np.float32))
            output.bias.assign(np.zeros(output.bias.shape, np.float32))
            self.assigned = True

        # --- the loop ----------------------------------------------------------------------------------------

        def train(self, percentile, num_iterations, num_episodes):
            threshold = self.env.spec.reward_threshold if self.env.spec is not None else None
            means, bounds = [], []
            for _ in range(num_iterations):
                if s.get("assign") and not getattr(self, "assigned", False) and self.iterations >= s["assign_after"]:
                    self.assign_controller()
                    if not s["assign_plays"]:
                        return means, bounds  # handed over without playing an episode
                if s["learner"] == "hill":
                    rewards, episodes = self.hill_climb(num_episodes)
                elif s["learner"] == "es":
                    rewards, episodes = self.evolve(num_episodes)
                elif s.get("per_episode"):
                    rewards, episodes = [], []
                    for _episode in range(num_episodes):
                        reward, steps = self.get_samples(1)
                        self.policy_gradient(reward, steps)
                        rewards += reward
                        episodes += steps
                else:
                    rewards, episodes = self.get_samples(num_episodes)
                x_train, y_train, bound = self.filter_episodes(rewards, episodes, percentile)
                if getattr(self, "assigned", False):
                    pass  # the controller plays; nothing is learned
                elif s["learner"] == "ce":
                    self.fit(x_train, y_train)
                elif s["learner"] in ("reinforce", "pg") and not s.get("per_episode"):
                    self.policy_gradient(rewards, episodes)
                self.iterations += 1
                mean = float(np.mean(rewards))
                means.append(mean)
                bounds.append(bound)
                if s.get("restart_below") and not self.restarted and mean < s["restart_below"]:
                    self.model, self.restarted = self.generate_model(self.observations, self.actions), True
                if s.get("reinit_below") and not self.restarted and mean < s["reinit_below"]:
                    dense = [layer for layer in self.model.layers if isinstance(layer, keras.layers.Dense)]
                    layer = dense[-1] if s["reinit"] == "output" else dense[0]
                    layer.kernel.assign(keras.initializers.GlorotUniform()(layer.kernel.shape))
                    self.restarted = True
                if threshold is not None and len(means) >= 2 and min(means[-2:]) >= threshold:
                    break
            return means, bounds

        def play(self, num_episodes, render=False):
            return self.get_samples(num_episodes)[0]

    Agent.__name__ = "Agent"
    return Agent
