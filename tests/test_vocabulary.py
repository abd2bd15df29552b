"""The one table of names, labels and colours (vinepaper.vocabulary) names exactly what the registries hold, and
every table, figure and command-line list that names agents reads it."""

import pytest

from vinepaper import vocabulary


def test_the_vocabulary_names_every_registered_agent_and_planner_and_nothing_else():
    from vinepaper.agents.registry import ALGOS
    from vinepaper.planners import PLANNERS
    from vinepaper.profiles import load_profile, profile_names

    assert set(vocabulary.ALGOS) == set(ALGOS)
    assert {t.name for t in vocabulary.TERMS if t.family == "planner"} == set(PLANNERS)
    from vinepaper.experiments.controllers import CONTROLLERS

    assert [t.name for t in vocabulary.TERMS if t.family == "controller"] == list(CONTROLLERS)
    for t in vocabulary.TERMS:
        if "@" in t.name:  # an agent of another profile: that profile trains it
            algo, profile = t.name.split("@")
            assert algo in ALGOS and profile in profile_names() and algo in load_profile(profile).algos, t.name
    assert vocabulary.PIPELINE_ALGOS == ("sac", "td3", "td3_bc", "ppo")  # the paper's order, the TD3 variant
    from vinepaper.analysis import findings, results

    assert results.AGENTS == findings.AGENTS == vocabulary.PAPER_AGENTS == ("sac", "td3", "ppo")  # Table 1's


def test_labels_and_colours_come_from_the_table():
    from vinepaper.analysis import plotting, results

    assert plotting.agent_label("sac_nomem") == "SAC (memory removed)" == vocabulary.label("sac_nomem")
    assert plotting.agent_label("unknown_agent") == "UNKNOWN_AGENT"
    assert plotting.AGENT_COLORS["sac"] == "C0" and "sac_ff" not in plotting.AGENT_COLORS  # the default cycle
    assert results.known_algos() == vocabulary.ALGOS
    colours = [c for c in vocabulary.colours().values()]
    assert len(colours) == len(set(colours))  # no two methods share a colour
    with pytest.raises(ValueError, match="family"):
        vocabulary.Term("x", "X", "robot", False)


def test_the_command_line_lists_the_real_profiles_and_agents(capsys):
    from vinepaper.experiments import cli
    from vinepaper.profiles import profile_names

    with pytest.raises(SystemExit):
        cli.main(["results", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name in profile_names():
        assert name in text.replace("- ", "-")
    assert ",".join(vocabulary.PIPELINE_ALGOS) in text


def test_a_run_id_names_its_directory_and_parses_back(tmp_path):
    from vinepaper.paths import RunId

    rid = RunId("quick", "td3_bc", 7)
    assert rid.name == "td3_bc-seed7" and rid.dir(tmp_path) == tmp_path / "quick" / "td3_bc-seed7"
    assert RunId.parse("quick", rid.name) == rid and RunId.of(rid.pretrained(tmp_path)) == rid
    assert RunId.parse("paper", "sac_nomem-seed12") == RunId("paper", "sac_nomem", 12)
    for bad in ("sac", "sac-seed", "sac-seedx", "-seed3", "checkpoints"):
        with pytest.raises(ValueError, match="not a run's name"):
            RunId.parse("quick", bad)
    assert rid.flags == "--algo td3_bc --seed 7 --profile quick" and rid.label.endswith(", seed 7")
    assert rid.label.startswith(vocabulary.label("td3_bc"))


def test_the_runs_of_a_profile_are_the_folders_whose_names_parse(tmp_path):
    from vinepaper.paths import RunId

    for name in ("sac-seed10", "sac-seed2", "sac_ff-seed0", "ppo-seed1", "sac-seedx", "checkpoints"):
        (tmp_path / "quick" / name).mkdir(parents=True)
    (tmp_path / "quick" / "td3-seed0").write_text("a file, not a run")
    assert [r.name for r in RunId.runs(tmp_path / "quick")] == ["ppo-seed1", "sac-seed2", "sac-seed10",
                                                                 "sac_ff-seed0"]
    assert [r.seed for r in RunId.runs(tmp_path / "quick", "sac")] == [2, 10]  # sac_ff is another algorithm
    assert RunId.runs(tmp_path / "none") == [] and RunId.glob("sac") == "sac-seed*"


def test_every_unknown_name_is_answered_with_the_closest_known_one():
    from vinepaper.agents.registry import agent_spec
    from vinepaper.config import ConfigError, did_you_mean
    from vinepaper.planners import get_planner
    from vinepaper.profiles import load_profile

    assert did_you_mean("quik", ["smoke", "quick"]) == " Did you mean 'quick'?" and did_you_mean("zzz", ["a"]) == ""
    with pytest.raises(ValueError, match="Did you mean 'sac_nomem'"):
        agent_spec("sac_nomen")
    with pytest.raises(ValueError, match="Did you mean 'weighted_astar'"):
        get_planner("weighted_astr")
    with pytest.raises(ConfigError, match="Did you mean 'quick-safespeed'"):
        load_profile("quick-safespeeed")


def test_every_subcommand_is_one_function_of_the_dispatch_table():
    from vinepaper.experiments import cli

    sub = next(a for a in cli.build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    assert set(sub.choices) == set(cli.COMMANDS)
    assert all(callable(f) for f in cli.COMMANDS.values())


def test_each_subcommand_s_arguments_are_one_function_of_the_parser():
    import argparse

    from vinepaper.experiments import cli, cliparser

    added = []
    for add in cliparser.PARSERS:  # each function alone on a bare parser: what it adds is its own
        sub = argparse.ArgumentParser().add_subparsers(dest="command")
        add(sub, "a profile")
        assert sub.choices, f"{add.__name__} adds no subcommand"
        added += list(sub.choices)
    assert sorted(added) == sorted(set(added)) == sorted(cli.COMMANDS)
    help_text = cli.build_parser().format_help()
    assert help_text.index("results") < help_text.index("publish") < help_text.index("verify") < help_text.index(
        "train")
