"""Extension by registration: an agent of one's own is one call (vinepaper.agents.register_agent), and training,
the command line, the profiles, the tables and the figures take it as one of vinepaper's own."""

import pytest

from vinepaper import vocabulary
from vinepaper.agents import registry

WIDE = {"name": "sac_wide", "summary": "SAC, feed-forward, 32-unit layers", "cls": "stable_baselines3:SAC",
        "label": "SAC (wide)", "colour": "olive", "policy": "MlpPolicy", "policy_kwargs": {"net_arch": [32, 32]},
        "defaults": {"learning_starts": 100, "batch_size": 16},
        "budgets": {"smoke": {"total_timesteps": 300, "hyper": {"buffer_size": 5000}}}}


@pytest.fixture
def wide():
    spec = registry.register_agent(**WIDE)
    try:
        yield spec
    finally:
        registry.unregister_agent("sac_wide")


def test_one_call_names_builds_and_budgets_a_new_agent(wide, capsys):
    from vinepaper.agents.hyper import check_hyper
    from vinepaper.analysis import plotting, results
    from vinepaper.config import ConfigError
    from vinepaper.experiments import cli
    from vinepaper.profiles import load_profile

    assert registry.agent_spec("sac_wide") is wide and "sac_wide" in registry.ALGOS
    assert vocabulary.ALGOS[-1] == "sac_wide" and results.known_algos()[-1] == "sac_wide"  # after vinepaper's own
    assert plotting.agent_label("sac_wide") == "SAC (wide)" and plotting.AGENT_COLORS["sac_wide"] == "olive"
    smoke = load_profile("smoke")
    assert smoke.budget("sac_wide").total_timesteps == 300 and "sac_wide" not in smoke.pipeline_algos
    with pytest.raises(ConfigError, match="no budget"):
        load_profile("quick").budget("sac_wide")
    check_hyper("sac_wide", {"learning_starts": 50})
    with pytest.raises(ConfigError, match="no hyperparameter"):
        check_hyper("sac_wide", {"learning_sarts": 50})
    with pytest.raises(SystemExit):
        cli.main(["train", "--help"])
    assert "sac_wide" in capsys.readouterr().out  # the command line's list of agents


def test_the_new_agent_is_built_with_its_network():
    from vinepaper.agents import make_agent
    from vinepaper.agents.vecenv import VineyardVecEnv

    registry.register_agent(**WIDE)
    try:
        env = VineyardVecEnv(2, "synthetic", seed=0)
        model = make_agent("sac_wide", env, seed=0)
        sizes = [m.out_features for m in model.policy.actor.latent_pi if hasattr(m, "out_features")]
        assert sizes == [32, 32] and model.learning_starts == 100 and model.batch_size == 16
    finally:
        registry.unregister_agent("sac_wide")


def test_a_registration_is_refused_with_the_reason_and_leaves_nothing_behind():
    with pytest.raises(ValueError, match="new identifier"):
        registry.register_agent(**{**WIDE, "name": "sac"})
    with pytest.raises(ValueError, match="module:Class"):
        registry.register_agent(**{**WIDE, "cls": "SAC"})
    with pytest.raises(TypeError, match="no AgentSpec field"):
        registry.register_agent(**WIDE, netwrks=("a", "b"))
    with pytest.raises(ValueError, match="budgets maps profile names"):
        registry.register_agent(**{**WIDE, "budgets": {"smoke": 300}})
    assert "sac_wide" not in registry.AGENTS and vocabulary.term("sac_wide") is None
    with pytest.raises(ValueError, match="vinepaper's own"):
        registry.unregister_agent("ppo")
    with pytest.raises(ValueError, match="vinepaper's own"):
        vocabulary.unregister("sac")


@pytest.mark.slow
def test_the_new_agent_trains_and_is_evaluated_by_the_test_protocol(wide, tmp_path):
    from vinepaper.experiments.evaluation import evaluate_run
    from vinepaper.experiments.training import TrainArgs, train

    run = train(TrainArgs(algo="sac_wide", seed=0, profile="smoke", map_source="synthetic", runs_dir=str(tmp_path),
                          progress_bar=False))
    assert run.name == "sac_wide-seed0" and (run / "policy.safetensors").exists()
    result, info = evaluate_run(run, "sac_wide", map_source="synthetic", profile="smoke", seed=0, write=False)
    assert info["algo"] == "sac_wide" and len(result["evaluations"]) == 2


def test_the_agent_example_of_the_architecture_page_registers_an_agent():
    """docs/architecture.md's register_agent example runs as written and makes a trainable agent."""
    import re
    import textwrap

    from vinepaper import paths
    from vinepaper.profiles import load_profile

    page = (paths.ROOT / "docs" / "architecture.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", page, re.S) if "register_agent(" in b)
    exec(compile(textwrap.dedent(block), "docs/architecture.md", "exec"), {})
    try:
        assert registry.agent_spec("sac_wide").policy_kwargs["net_arch"] == [512, 512]
        assert load_profile("quick").budget("sac_wide").total_timesteps == 800000
        assert vocabulary.label("sac_wide") == "SAC (feed-forward, wide)"
    finally:
        registry.unregister_agent("sac_wide")
