"""``init``: Agent(env) stores the env, reads both sizes from it and builds the model with generate_model."""

from __future__ import annotations

from grader.check import ERRORS, Check, Context, Result, call, has_todo
from grader.sandbox.child import Child, describe_number, operation
from grader.messages import Messages, Said, hint
from kitcore.envs import ENV_ID, make_env

INIT_ENVS = [(ENV_ID, 4, 2), ("Acrobot-v1", 6, 3), ("MountainCar-v0", 2, 3)]
"""(env id, observations, actions): CartPole and two envs of other sizes, so that hard-coded sizes show."""
CARTPOLE_SIZES = {"observations": 4, "actions": 2}
"""What a hard-coded size is likely to be: CartPole's, the lectorial's env."""
SIZE_SOURCES = {"observations": "int(env.observation_space.shape[0])", "actions": "int(env.action_space.n)"}
"""Where __init__ reads each size from."""

FOR_ENV = "For {env_id} ({observations} observations, {actions} actions): "
MESSAGES = Messages(
    "init",
    trains_at_import="Importing the file played {steps} env steps and called fit/train_on_batch {fits} times: put "
                     "training and playing under if __name__ == \"__main__\": so that importing the file runs "
                     "nothing.",
    env_not_kept=FOR_ENV + "self.env is not the env given to Agent(env)",
    wrong_size=FOR_ENV + "self.{name} is {got!r}, expected {expected} ({source}).",
    # "It looks" needs its sentence: a hint line of its own would be the report's next step without it
    hard_coded=FOR_ENV + "self.{name} is {got!r}, expected {expected} ({source}). It looks hard-coded: read it from "
                         "the env.",
    size_not_int=FOR_ENV + "self.{name} is a {type}, expected a plain int: {source}.",
    size_missing="self.{name} is missing: __init__ must set it ({source}); it set {found}.",
    generate_model_calls=FOR_ENV + "__init__ called self.generate_model {count} times; expected once: self.model = "
                                   "self.generate_model(num_input_dim=..., num_output_dim=...)",
    generate_model_arguments=FOR_ENV + "generate_model got ({shown}), expected ({observations}, {actions}) as ints.",
    numpy_int_arguments=hint("the contract's sizes are plain ints: wrap env.action_space.n (a numpy.int64) in int()."),
    model_not_returned=FOR_ENV + "self.model is not what generate_model returned",
)


def check_init(ctx: Context, result: Result) -> None:
    """Agent(env) stores the env, reads both sizes from it and builds the model with generate_model.

    generate_model is replaced by a recorder here, so this check proves
    __init__ alone: the sizes it passes, as plain ints, for three envs.
    """
    counts = (ctx.sandbox.load or {}).get("counts", {})
    if counts.get("steps") or counts.get("fits"):
        result.fail(MESSAGES.trains_at_import(steps=counts.get("steps", 0), fits=counts.get("fits", 0)))
    for env_id, observations, actions in INIT_ENVS:
        outcome = call(ctx, result, build_agent, {"env_id": env_id}, 60, f"Agent(gymnasium.make({env_id!r}))",
                       "__init__")
        if outcome is None:  # what the first env shows, the others would repeat
            break
        problems = agent_problems(outcome.value, {"env_id": env_id, "observations": observations, "actions": actions})
        for said in problems:  # a problem of __init__ is told once, at the first env it shows on, not for each env
            if not any(said.id == told.id and said.values.get("name") == told.values.get("name")
                       for told in result.said):
                result.fail(said)
        if not problems:
            result.details.append(f"{env_id}: observations {observations}, actions {actions}, model from "
                                  "generate_model")
    if has_todo(ctx, "__init__") and result.said and not result.has(ERRORS.todo_marker.id):
        result.fail(ERRORS.todo_marker(method="__init__"))
    if not result.said:
        result.score = result.max_score


def agent_problems(value: dict, env: dict) -> list[Said]:
    """What is wrong with the agent __init__ built on one env (empty: nothing), each problem with its hint.

    ``env`` holds the env's id and its two sizes, the values every message of this env shows.
    """
    problems = [] if value["env_is_self_env"] else [MESSAGES.env_not_kept(**env)]
    for name in ("observations", "actions"):
        if name in value.get("missing", ()):
            found = ", ".join(f"self.{attribute}" for attribute in value.get("set", [])) or "nothing"
            problems.append(MESSAGES.size_missing(name=name, source=SIZE_SOURCES[name], found=found))
        else:
            problems += size_problems(name, value[name], env)
    calls = value["calls"]
    if len(calls) != 1:
        return problems + [MESSAGES.generate_model_calls(count=len(calls), **env)]
    problems += argument_problems(calls[0], env)
    if not value["model_is_returned"]:
        problems.append(MESSAGES.model_not_returned(**env))
    return problems


def size_problems(name: str, got: dict, env: dict) -> list[Said]:
    """self.observations or self.actions: expected the env's size, a plain int."""
    expected = env[name]
    if got["type"] == "int" and got["value"] == expected:
        return []
    values = {"name": name, "got": got["value"], "expected": expected, "source": SIZE_SOURCES[name], **env}
    if got["value"] == expected:  # the right number, not a plain int (numpy.int64): the contract's sizes are ints
        type_name = got["type"] if got["type"] in ("float", "str", "bool") else f"numpy.{got['type']}"
        return [MESSAGES.size_not_int(type=type_name, **values)]
    if got["value"] == CARTPOLE_SIZES[name]:  # CartPole's size on an env of other sizes
        return [MESSAGES.hard_coded(**values)]
    return [MESSAGES.wrong_size(**values)]


def argument_problems(recorded: dict, env: dict) -> list[Said]:
    """The one generate_model call: expected (observations, actions), as plain ints, by position or by name."""
    keywords = recorded["kwargs"]
    arguments = list(recorded["args"]) + [keywords[name] for name in ("num_input_dim", "num_output_dim")
                                          if name in keywords]
    given = [(argument["type"], argument["value"]) for argument in arguments]
    expected = (env["observations"], env["actions"])
    if given == [("int", size) for size in expected]:
        return []
    shown = ", ".join(f"{value!r} ({type_name})" for type_name, value in given)
    said = [MESSAGES.generate_model_arguments(shown=shown, **env)]
    if any(type_name != "int" and value in expected for type_name, value in given):
        said.append(MESSAGES.numpy_int_arguments())
    return said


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
        "missing": [name for name in ("observations", "actions") if not hasattr(agent, name)],
        "set": sorted(name for name in vars(agent) if not name.startswith("_")),
        "model_is_returned": getattr(agent, "model", None) is grader_model,
    }


CHECK = Check("init", 10, "Agent(env) stores the env and reads the sizes from it, for envs of three sizes", "__init__",
              check_init, operations=(build_agent,), messages=MESSAGES)
