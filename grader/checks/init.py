"""``init``: Agent(env) stores the env, reads both sizes from it and builds the model with generate_model."""

from __future__ import annotations

from grader.check import Check, Context, Result, call, has_todo
from grader.child import Child, describe_number, operation
from kitcore.envs import ENV_ID, make_env

INIT_ENVS = [(ENV_ID, 4, 2), ("Acrobot-v1", 6, 3), ("MountainCar-v0", 2, 3)]


def check_init(ctx: Context, result: Result) -> None:
    """Agent(env) stores the env, reads both sizes from it and builds the model with generate_model.

    generate_model is replaced by a recorder here, so this check proves
    __init__ alone: the sizes it passes, as plain ints, for three envs.
    """
    counts = (ctx.sandbox.load or {}).get("counts", {})
    if counts.get("steps") or counts.get("fits"):
        result.fail(f"Importing the file played {counts.get('steps', 0)} env steps and called fit/train_on_batch "
                    f"{counts.get('fits', 0)} times: put training and playing under "
                    "if __name__ == \"__main__\": so that importing the file runs nothing.")
    for env_id, observations, actions in INIT_ENVS:
        outcome = call(ctx, result, build_agent, {"env_id": env_id}, 60, f"Agent(gymnasium.make({env_id!r}))", "__init__")
        if outcome is None:
            break
        value = outcome.value
        problems = []
        if not value["env_is_self_env"]:
            problems.append("self.env is not the env given to Agent(env)")
        for name, expected, source in (("observations", observations, "env.observation_space.shape[0]"),
                                       ("actions", actions, "int(env.action_space.n)")):
            got = value[name]
            if got["type"] != "int" or got["value"] != expected:
                cartpole_value = {"observations": 4, "actions": 2}[name]
                hard = (" It looks hard-coded: read it from the env." if got["value"] == cartpole_value
                        and expected != cartpole_value else "")
                kind = f" ({got['type']}: use int(...))" if got["type"] not in ("int",) and got["value"] == expected else ""
                problems.append(f"self.{name} is {got['value']!r}{kind}, expected {expected} ({source}).{hard}")
        calls = value["calls"]
        if len(calls) != 1:
            problems.append(f"__init__ called self.generate_model {len(calls)} times; expected once: "
                            "self.model = self.generate_model(num_input_dim=..., num_output_dim=...)")
        else:
            arguments = list(calls[0]["args"]) + [calls[0]["kwargs"].get(k) for k in ("num_input_dim", "num_output_dim")
                                                   if k in calls[0]["kwargs"]]
            given = [(a["type"], a["value"]) for a in arguments]
            if given != [("int", observations), ("int", actions)]:
                shown = ", ".join(f"{v!r} ({t})" for t, v in given)
                hint = " Hint: numpy.int64 is not an int for Keras' Dense(units=...): wrap it in int()." if any(
                    t != "int" and v in (observations, actions) for t, v in given) else ""
                problems.append(f"generate_model got ({shown}), expected ({observations}, {actions}) as ints.{hint}")
            if not value["model_is_returned"]:
                problems.append("self.model is not what generate_model returned")
        if problems:
            result.fail(f"For {env_id} ({observations} observations, {actions} actions): " + " ".join(problems))
        else:
            result.details.append(f"{env_id}: observations {observations}, actions {actions}, model from generate_model")
    if has_todo(ctx, "__init__") and result.lines:
        result.lines.append("(Agent.__init__ still has its TODO(student) marker.)")
    if not result.lines:
        result.score = result.max_score


@operation
def build_agent(child: Child, env_id: str) -> dict:
    """Agent(env) with generate_model replaced by a recorder: __init__ on its own."""
    import keras

    calls = []
    grader_model = keras.Sequential([keras.Input((1,)), keras.layers.Dense(1)])

    class InitProbe(child.agent_class()):
        def generate_model(probe_self, *arguments, **keywords):
            calls.append({"args": [describe_number(value) for value in arguments],
                          "kwargs": {key: describe_number(value) for key, value in keywords.items()}})
            return grader_model

    env = make_env(env_id)
    env.reset(seed=child.seed)
    agent = InitProbe(env)
    return {
        "env_is_self_env": getattr(agent, "env", None) is env,
        "observations": describe_number(getattr(agent, "observations", None)),
        "actions": describe_number(getattr(agent, "actions", None)),
        "calls": calls,
        "model_is_returned": getattr(agent, "model", None) is grader_model,
        "has_model": hasattr(agent, "model"),
    }


CHECK = Check("init", 10, "Agent(env) stores the env and reads the sizes from it, for envs of three sizes", "__init__",
              check_init, operations=(build_agent,))
