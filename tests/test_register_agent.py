"""Extension by registration: an agent of one's own is one call (vinepaper.experiments.registration.register_agent),
and training, the command line, the profiles, the tables and the figures take it as one of vinepaper's own."""

import os
import subprocess
import sys

import pytest

from vinepaper import paths, vocabulary
from vinepaper.agents import registry
from vinepaper.experiments.registration import register_agent, unregister_agent

WIDE = {"name": "sac_wide", "summary": "SAC, feed-forward, 32-unit layers", "cls": "stable_baselines3:SAC",
        "label": "SAC (wide)", "colour": "olive", "policy": "MlpPolicy", "policy_kwargs": {"net_arch": [32, 32]},
        "defaults": {"learning_starts": 100, "batch_size": 16},
        "budgets": {"smoke": {"total_timesteps": 300, "hyper": {"buffer_size": 5000}}}}


@pytest.fixture
def wide():
    spec = register_agent(**WIDE)
    try:
        yield spec
    finally:
        unregister_agent("sac_wide")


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

    register_agent(**WIDE)
    try:
        env = VineyardVecEnv(2, "synthetic", seed=0)
        model = make_agent("sac_wide", env, seed=0)
        sizes = [m.out_features for m in model.policy.actor.latent_pi if hasattr(m, "out_features")]
        assert sizes == [32, 32] and model.learning_starts == 100 and model.batch_size == 16
        assert model.algo == "sac_wide"  # its files name it, not sac_ff (the same SB3 class)
    finally:
        unregister_agent("sac_wide")
    register_agent(**{**WIDE, "name": "sac_mine", "cls": "vinepaper.agents.recurrent:RecurrentSAC",
                      "networks": ("SACActor", "SACCritic"), "recurrent": True, "defaults": {}})
    try:
        with pytest.raises(TypeError, match="subclass it with algo = 'sac_mine'"):
            make_agent("sac_mine", env)
    finally:
        unregister_agent("sac_mine")


def test_a_registration_is_refused_with_the_reason_and_leaves_nothing_behind():
    from vinepaper.config import ConfigError
    from vinepaper.profiles import load_profile

    with pytest.raises(ValueError, match="already in the vocabulary"):
        register_agent(**{**WIDE, "name": "sac"})
    with pytest.raises(ValueError, match="new identifier"):
        register_agent(**{**WIDE, "name": "sac wide"})
    with pytest.raises(ValueError, match="module:Class"):
        register_agent(**{**WIDE, "cls": "SAC"})
    with pytest.raises(TypeError, match="no AgentSpec field"):
        register_agent(**WIDE, netwrks=("a", "b"))
    with pytest.raises(ConfigError, match="budgets maps profile names"):
        register_agent(**{**WIDE, "budgets": {"smoke": 300}})
    with pytest.raises(ConfigError, match="total_timestep"):  # a typo in a budget: named, before anything is added
        register_agent(**{**WIDE, "budgets": {"smoke": {"total_timestep": 300}}})
    with pytest.raises(ConfigError, match="Did you mean 'smoke'"):
        register_agent(**{**WIDE, "budgets": {"smok": {"total_timesteps": 300}}})
    assert "sac_wide" not in registry.AGENTS and vocabulary.term("sac_wide") is None
    assert "sac_wide" not in load_profile("smoke").algos and list(load_profile("quick").algos)  # profiles as they were
    with pytest.raises(ValueError, match="vinepaper's own"):
        unregister_agent("ppo")
    with pytest.raises(ValueError, match="vinepaper's own"):
        vocabulary.unregister("sac")


def test_a_budget_comes_after_the_profiles_own_agents_and_the_files_entry_wins(wide):
    from vinepaper.profiles import add_budgets, load_profile, remove_budgets

    smoke = load_profile("smoke")
    assert list(smoke.algos)[-1] == "sac_wide"  # after the file's own, in their order
    add_budgets("ppo", {"smoke": {"total_timesteps": 5}})
    try:
        assert load_profile("smoke").budget("ppo").total_timesteps == 2048  # the file's entry wins
    finally:
        remove_budgets("ppo")


def test_a_plugin_module_registers_for_every_process(tmp_path):
    """VINEPAPER_PLUGINS: the command line (a process of its own) knows an agent a plugin module registers."""
    (tmp_path / "my_agents.py").write_text(
        "from vinepaper.experiments.registration import register_agent\n"
        "register_agent('sac_tiny', 'SAC, 16 units', 'stable_baselines3:SAC', label='SAC (tiny)', pipeline=True,\n"
        "               policy='MlpPolicy', policy_kwargs={'net_arch': [16]},\n"
        "               budgets={'smoke': {'total_timesteps': 300}})\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(paths.ROOT)]),
           "VINEPAPER_PLUGINS": "my_agents"}
    help_ = subprocess.run([sys.executable, "-m", "vinepaper.experiments.cli", "train", "--help"], env=env,
                           capture_output=True, text=True, timeout=120)
    assert help_.returncode == 0 and "sac_tiny" in " ".join(help_.stdout.split())
    code = "from vinepaper.profiles import load_profile; print(load_profile('smoke').pipeline_algos)"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert "'sac_tiny'" in out.stdout  # the pipeline's default agents under smoke
    bad = subprocess.run([sys.executable, "-c", "import vinepaper.vocabulary"], capture_output=True, text=True,
                         env={**env, "VINEPAPER_PLUGINS": "my_agent"}, timeout=120)
    assert bad.returncode != 0 and "VINEPAPER_PLUGINS names 'my_agent'" in bad.stderr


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

    from vinepaper.profiles import load_profile

    page = (paths.ROOT / "docs" / "architecture.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", page, re.S) if "register_agent(" in b)
    exec(compile(textwrap.dedent(block), "docs/architecture.md", "exec"), {})
    try:
        assert registry.agent_spec("sac_wide").policy_kwargs["net_arch"] == [512, 512]
        assert load_profile("quick").budget("sac_wide").total_timesteps == 800000
        assert vocabulary.label("sac_wide") == "SAC (feed-forward, wide)"
    finally:
        unregister_agent("sac_wide")
