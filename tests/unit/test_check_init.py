"""check_init on scripted answers of build_agent: what __init__ stored, the sizes, the generate_model call.

Each answer is what the child's build_agent returns for one env: whether
self.env is the env given, the two sizes as ``describe_number`` gives them,
the recorded generate_model calls and whether self.model is what it returned.
"""

from __future__ import annotations

from grader.check import Result
from grader.checks.init import CHECK, INIT_ENVS, build_agent, check_init
from tests.unit.fakes import FakeSandbox, fake_context, raised

SIZES = {env_id: (observations, actions) for env_id, observations, actions in INIT_ENVS}


def number(value, type_name: str = "int") -> dict:
    """A value as describe_number sends it: numpy.int64(3) is {"type": "int64", "value": 3}."""
    return {"type": type_name, "value": value}


def agent(observations=None, actions=None, arguments=None, keywords=None, calls=1, env_is_self_env=True,
          model_is_returned=True, size_type="int", argument_type="int"):
    """build_agent's answer for each env: __init__ as the solution writes it, with what the test changes."""
    def answer(arguments_of_call: dict) -> dict:
        expected = SIZES[arguments_of_call["env_id"]]
        sizes = [number(observations or expected[0], size_type), number(actions or expected[1], size_type)]
        given = [number(size, argument_type) for size in (arguments or expected)]
        call = ({"args": [], "kwargs": dict(zip(("num_input_dim", "num_output_dim"), given))} if keywords
                else {"args": given, "kwargs": {}})
        return {"env_is_self_env": env_is_self_env, "observations": sizes[0], "actions": sizes[1],
                "calls": [call] * calls, "model_is_returned": model_is_returned}
    return answer


def graded(answer, load: dict | None = None, todo: bool = False) -> tuple[Result, FakeSandbox]:
    sandbox = FakeSandbox({build_agent: answer}, load=load)
    ctx = fake_context(sandbox)
    ctx.description["methods"]["__init__"]["todo"] = todo
    result = Result(CHECK.id, CHECK.points)
    check_init(ctx, result)
    return result, sandbox


def test_an_init_that_reads_both_sizes_from_every_env_gets_full_marks():
    for keywords in (False, True):
        result, sandbox = graded(agent(keywords=keywords))
        assert result.score == CHECK.points and not result.said, result.lines
        assert [arguments["env_id"] for arguments in sandbox.called(build_agent)] == list(SIZES)
        assert len(result.details) == len(INIT_ENVS)


def test_cartpoles_sizes_on_other_envs_look_hard_coded():
    result, _ = graded(agent(observations=4, actions=2, arguments=(4, 2)))
    assert result.score == 0
    assert result.has("init.hard-coded", "init.generate-model-arguments")
    assert not result.has("init.wrong-size")
    assert result.lines[0] == ("For Acrobot-v1 (6 observations, 3 actions): self.observations is 4, expected 6 "
                               "(int(env.observation_space.shape[0])). It looks hard-coded: read it from the env.")
    assert "generate_model got (4 (int), 2 (int)), expected (6, 3) as ints." in result.lines[2]


def test_sizes_of_another_env_are_wrong_but_not_hard_coded():
    result, _ = graded(agent(observations=2, actions=3, arguments=(2, 3)))
    assert result.has("init.wrong-size") and not result.has("init.hard-coded")
    assert "self.observations is 2, expected 4" in result.lines[0]


def test_numpy_int64_sizes_are_told_to_be_wrapped_in_int_once():
    result, _ = graded(agent(size_type="int64", argument_type="int64"))
    assert result.score == 0
    assert result.has("init.size-not-int", "init.numpy-int-arguments")
    assert ("For CartPole-v0 (4 observations, 2 actions): self.observations is a numpy.int64, expected a plain int: "
            "int(env.observation_space.shape[0]).") in result.lines
    assert not any("expected 4" in line or "is 4" in line for line in result.lines)  # never "is 2, expected 2"
    hints = [said for said in result.said if said.id == "init.numpy-int-arguments"]
    assert len(hints) == 1 and hints[0].line.startswith("Hint: the contract's sizes are plain ints")
    assert [said.id for said in result.said].count("init.size-not-int") == 2  # once per size, not once per env


def test_a_missing_size_is_missing_once_and_names_what_init_set():
    def answer(arguments: dict) -> dict:
        value = agent()(arguments)
        return {**value, "observations": number(None, "NoneType"), "actions": number(None, "NoneType"),
                "missing": ["observations", "actions"], "set": ["env", "model", "num_actions", "num_observations"]}
    result, _ = graded(answer)
    assert result.score == 0 and [said.id for said in result.said] == ["init.size-missing", "init.size-missing"]
    assert result.lines[0] == ("self.observations is missing: __init__ must set it (int(env.observation_space.shape[0])"
                               "); it set self.env, self.model, self.num_actions, self.num_observations.")
    assert not any("None" in line for line in result.lines)


def test_generate_model_called_twice_or_never():
    for calls in (2, 0):
        result, _ = graded(agent(calls=calls))
        assert result.has("init.generate-model-calls") and result.score == 0
        assert f"__init__ called self.generate_model {calls} times; expected once" in result.lines[0]


def test_generate_model_called_with_wrong_arguments_gets_no_int_hint():
    result, _ = graded(agent(arguments=(1, 1)))
    assert result.has("init.generate-model-arguments") and not result.has("init.numpy-int-arguments")


def test_a_model_not_the_one_generate_model_returned():
    result, _ = graded(agent(model_is_returned=False))
    assert result.has("init.model-not-returned") and result.score == 0


def test_self_env_not_the_env_given():
    result, _ = graded(agent(env_is_self_env=False))
    assert result.has("init.env-not-kept") and result.score == 0
    assert result.lines[0] == "For CartPole-v0 (4 observations, 2 actions): self.env is not the env given to Agent(env)"


def test_training_at_import_time_costs_the_check_and_names_the_main_guard():
    result, _ = graded(agent(), load={"counts": {"steps": 200, "fits": 3}})
    assert result.has("init.trains-at-import") and result.score == 0
    assert result.lines == ("Importing the file played 200 env steps and called fit/train_on_batch 3 times: put "
                            "training and playing under if __name__ == \"__main__\": so that importing the file runs "
                            "nothing.",)


def test_a_failing_init_stops_after_the_first_env_with_one_todo_note():
    result, sandbox = graded(raised("boom"), todo=True)
    assert len(sandbox.called(build_agent)) == 1
    assert result.has("error.raised") and result.score == 0
    assert [said.id for said in result.said].count("error.todo-marker") == 1


def test_the_todo_marker_is_noted_only_beside_a_problem():
    result, _ = graded(agent(observations=4, actions=2, arguments=(4, 2)), todo=True)
    assert result.said[-1].id == "error.todo-marker"
    assert result.lines[-1] == "(Agent.__init__ still has its TODO(student) marker.)"
    result, _ = graded(agent(), todo=True)
    assert result.score == CHECK.points and not result.said
