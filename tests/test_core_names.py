"""The core names no task: the training loop, the learner table, the compiled programs, the host loop, play and
render, checkpoints, logs and processes hold no curriculum's, metric's or task's word in their code (docstrings and
comments may explain what plugs in). The words belong to the envs (sra/envs), the curricula (sra/curricula.py), the
samplers (sra/goals) and the studies (sweeps/); the command line's task flags (--onset, --goals, ...) are the curricula's
own (`Curriculum.add_flags`), and a study fixes task values through `Study.hyper`."""

import ast
import io
import os
import re
import tokenize

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CORE = ("loop", "learners", "programs", "sweep", "agent", "render", "checkpoint", "runlog", "launch", "distributed",
        "cli", "study", "errors")
TASK_WORDS = re.compile(r"\b(onset\w*|penalty\w*|touch\w*|goals?|goal_\w+|maturation\w*|mat_\w+|lesson\w*|isi(?:_\w+)?|"
                        r"reacher|walker)\b", re.IGNORECASE)


def task_words(source: str):
    """(line, token) of every code token (a name or a string literal that is not a docstring) with a task word."""
    docstrings = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            docstrings.update(range(node.lineno, node.end_lineno + 1))
    return [(tok.start[0], tok.string) for tok in tokenize.generate_tokens(io.StringIO(source).readline)
            if tok.type in (tokenize.NAME, tokenize.STRING) and tok.start[0] not in docstrings
            and TASK_WORDS.search(tok.string)]


@pytest.mark.parametrize("module", CORE)
def test_core_module_names_no_task(module):
    with open(os.path.join(ROOT, "sra", f"{module}.py")) as f:
        hits = task_words(f.read())
    assert not hits, f"sra/{module}.py names a task in its code: {hits[:10]}"


def test_the_check_finds_task_words_where_they_are():
    assert task_words("x = state.info['touched']\ndef f(onset):\n    '''the onset'''\n    return onset\n") == [
        (1, "'touched'"), (2, "onset"), (4, "onset")]
    with open(os.path.join(ROOT, "sra", "curricula.py")) as f:
        assert any(tok == '"--onset"' for _, tok in task_words(f.read()))  # the flag lives with its curriculum


def test_the_curricula_own_their_flags():
    """Every task flag train.py has comes from a registered curriculum's `add_flags`, and the flags still parse to
    what they set."""
    import argparse

    from sra import cli, curricula
    own = argparse.ArgumentParser()
    curricula.add_flags(own)
    mine = {s for a in own._actions for s in a.option_strings} - {"-h", "--help"}
    assert {"--onset", "--onsets", "--penalty", "--onset-gating", "--goals", "--maturation"} <= mine
    flags = {s for a in cli.parser()._actions for s in a.option_strings}
    assert mine <= flags
    args = cli.parser().parse_args(["--onset", "8e5", "--penalty", "0.004", "--goals", "sagg", "--onsets", "0,1.5"])
    got = curricula.from_flags(args)
    assert got["hyper"] == {"onset": 800_000.0, "penalty": 0.004} and got["config"] == {"goals": "sagg"}
    assert got["grid"] == {"onset": [0.0, 2.0]} and got["defaults"] == {"onset": 400_000.0}
    with pytest.raises(ValueError, match="--penalty must be a finite number >= 0, got -1.0"):
        curricula.from_flags(cli.parser().parse_args(["--penalty", "-1"]))


@pytest.fixture
def a_new_curriculum():
    """A curriculum registered for one test, then removed (its parameter would otherwise change every later
    Hyper's structure in this process)."""
    from sra import config as C
    from sra import curricula

    class Noise(curricula.Curriculum):
        name = "noise"
        params = {"noise_scale": (0.5, "how much noise")}
        columns = ("noise_scale",)

        @staticmethod
        def applies(config, env):
            return False

    curricula.register_curriculum(Noise)
    yield Noise
    curricula.CURRICULA.remove(Noise)
    del C.CURRICULUM_PARAMS["noise"], C.PARAM_OWNER["noise_scale"]


def test_a_new_curriculum_brings_its_own_traced_parameters(a_new_curriculum):
    """No edit to Hyper: a registered curriculum's parameters are nested under its name, go by their own name as a
    sweep axis and in the learner table, and survive config.json."""
    from sra import curricula
    from sra.config import Hyper
    from sra.learners import Learners, grid
    h = Hyper.create(noise_scale=2.0, onset=4e5)
    assert float(h.curricula["noise"]["noise_scale"]) == 2.0 and float(h.curricula["penalty"]["onset"]) == 4e5
    assert float(h.noise_scale) == 2.0 and float(h.replace(noise_scale=3.0).curricula["noise"]["noise_scale"]) == 3.0
    learners = grid(Hyper.create(), [0, 1], noise_scale=[1.0, 4.0])
    assert learners.table()["noise_scale"].tolist() == [1.0, 1.0, 4.0, 4.0]
    again = Learners.from_json(learners.to_json())
    assert again.hyper.curricula["noise"]["noise_scale"].tolist() == [1.0, 1.0, 4.0, 4.0]
    assert a_new_curriculum.fields == ("noise_scale",)

    class Clash(curricula.Curriculum):
        name = "clash"
        params = {"onset": (0.0, "taken by the penalty curriculum")}
    with pytest.raises(ValueError, match="'onset' of curriculum 'clash' is taken by 'penalty'"):
        curricula.register_curriculum(Clash)
    assert Clash not in curricula.CURRICULA


def test_a_new_sampler_brings_its_own_traced_parameters():
    """Samplers declare their own traced parameters: the region trees get SaggParams made of theirs, a sampler
    without any gets None, and one registered later adds its parameter to every Hyper (then is removed)."""
    from sra import config as C
    from sra import curricula
    from sra import goals as G
    from sra.config import Hyper
    from sra.goals import samplers as S
    values = Hyper.create(goal_p_mode1=0.5, goal_p_mode2=0.4).curricula["goals"]
    tree = G.traced_params("sagg", values)
    assert isinstance(tree, G.SaggParams) and float(tree.p_mode1) == 0.5 and float(tree.p_mode3) == pytest.approx(0.1)
    assert G.traced_params("uniform", values) is None and G.sampler_params("uniform") == {}
    assert set(G.sampler_params("riac")) == {"goal_p_mode1", "goal_p_mode2", "goal_p_mode3", "goal_sigma"}
    with pytest.raises(ValueError, match="sum to 1"):
        G.traced_params("sagg", dict(values, goal_p_mode1=0.9))
    before = (dict(curricula.GoalCurriculum.params), curricula.GoalCurriculum.fields)
    try:
        G.register_sampler("softmax_test", lambda *a, **k: None, {"softmax_temp": (2.0, "a temperature")},
                           lambda v: v["softmax_temp"])
        assert float(Hyper.create(softmax_temp=3.0).curricula["goals"]["softmax_temp"]) == 3.0
        assert "softmax_temp" in curricula.GoalCurriculum.fields
        assert float(G.traced_params("softmax_test", Hyper.create().curricula["goals"])) == 2.0
        with pytest.raises(ValueError, match="'goal_sigma' with default 0.3, but sampler 'sagg' has it with 0.1"):
            G.register_sampler("clash_test", lambda *a, **k: None, {"goal_sigma": (0.3, "")})
    finally:
        for registry in (S._FACTORIES, S._PARAMS, S._TRACED):
            registry.pop("softmax_test", None)
        curricula.GoalCurriculum.params, curricula.GoalCurriculum.fields = before
        C.CURRICULUM_PARAMS["goals"].pop("softmax_temp", None)
        C.PARAM_OWNER.pop("softmax_temp", None)
    assert "softmax_temp" not in Hyper.create().curricula["goals"]
