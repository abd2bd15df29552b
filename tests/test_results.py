"""Results: Table 1 from per-seed rows, the lagged correlation, training curves and the findings' logic."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from vinepaper.analysis import paper, results


def _df():
    rows = []
    for algo, base in (("sac", 25.0), ("td3", 23.0), ("ppo", 24.0)):
        for seed, dv in enumerate((0.0, 1.0, 2.0, 3.0)):
            for scenario, off in (("1", 0.0), ("2", 10.0)):
                rows.append({"algo": algo, "seed": seed, "scenario": scenario, "success": True,
                             "path_length_m": base + off + dv, "avg_impassability_pct": 10 + dv,
                             "max_impassability_pct": 40 + dv, "n_steps": 300 + 10 * dv, "collision_steps": 0})
    return pd.DataFrame(rows)


def test_table1_medians_and_quartiles_by_hand():
    base = {("1", "path_length_m"): {"weighted_astar": 27.0, "straight_line": 23.3}}
    t1 = results.table1(_df(), base)
    r = t1[(t1["scenario"] == "1") & (t1["metric"] == "path_length_m")].iloc[0]
    # SAC seeds: 25, 26, 27, 28 -> median 26.5, q25 25.75, q75 27.25
    assert (r["sac_median"], r["sac_q25"], r["sac_q75"], r["sac_n"]) == (26.5, 25.75, 27.25, 4)
    assert r["sac"] == "26.50 [25.75-27.25]"
    assert r["weighted_astar"] == 27.0 and r["paper_sac"] == 24.62 and r["paper_weighted_astar"] == 26.91
    assert np.isnan(t1[t1["metric"] == "avg_impassability_pct"].iloc[0]["weighted_astar"])
    shown = results.table1_display(t1)
    assert shown.iloc[0]["SAC paper"] == "24.62 [24.22-25.09]"
    scores = results.score_matrix(_df(), "path_length_m")
    assert scores["td3"].shape == (4, 2) and scores["td3"][0].tolist() == [23.0, 33.0]


def test_the_statistics_tables_hold_every_metric_agent_and_pair():
    from vinepaper.analysis import stats

    iqm, poi = results.statistics_tables(_df(), ["sac", "td3"], reps=200)
    assert len(iqm) == 3 * 2 and set(iqm["metric"]) == set(stats.METRICS)
    row = iqm[(iqm["metric"] == "path_length_m") & (iqm["algo"] == "sac")].iloc[0]
    scores = results.score_matrix(_df(), "path_length_m", ["sac", "td3"])
    assert (row["iqm"], row["ci_lo"], row["ci_hi"]) == stats.iqm_with_ci(scores, reps=200)["sac"]
    assert len(poi) == 3 * len(stats.improvement_matrix(scores, reps=200)) and {"x", "y", "p"} <= set(poi)


def test_lagged_correlation_finds_the_lag():
    rng = np.random.default_rng(0)
    y = rng.normal(size=400)
    x = np.roll(y, 7) * -1.0  # x follows y by 7 steps, inverted
    lags, r = results.lagged_correlation(x, y, max_lag=20)
    assert lags[np.nanargmin(r)] == 7 and r[np.nanargmin(r)] < -0.95
    assert abs(r[lags == 0][0]) < 0.2
    with pytest.raises(ValueError, match="one length"):
        results.lagged_correlation(x, y[:-1])


def test_training_curves_bin_by_percent_of_the_budget(tmp_path):
    for seed in (0, 1):
        run = tmp_path / f"ppo-seed{seed}"
        run.mkdir()
        ep = pd.DataFrame({"episode": range(10), "return": np.arange(10.0) + 100 * seed})
        ep.to_csv(run / "episodes.csv", index=False)
    per, agg = results.training_curves(tmp_path, ["ppo"], [0, 1], budgets={"ppo": 20}, n_bins=4)
    # budget 20 episodes, 4 bins of 5: the 10 logged episodes fill the first two bins
    s0 = per[per["seed"] == 0]["return"].to_numpy()
    assert s0[0] == pytest.approx(np.mean([0, 1, 2, 3, 4])) and s0[1] == pytest.approx(np.mean([5, 6, 7, 8, 9]))
    assert np.isnan(s0[2:]).all()
    assert agg["mean"].iloc[0] == pytest.approx((2.0 + 102.0) / 2) and agg["lo"].iloc[0] == pytest.approx(2.0)


def _medians(finding) -> dict:
    return {k: v for k, v in finding.values.items() if " CI " not in k}


def test_median_interval_by_hand():
    from vinepaper.analysis import stats

    # three seeds 1, 2, 3: a resample's median is 1 with probability 7/27, 3 with 7/27: both ends are in the 95 %
    assert stats.median_ci([1.0, 2.0, 3.0]) == (1.0, 3.0)
    assert stats.median_ci([5.0, 5.0, 5.0, 5.0]) == (5.0, 5.0)
    assert all(np.isnan(stats.median_ci([1.0, 2.0])))  # fewer than three seeds: no interval
    assert stats.median_ci([1.0, 2.0, np.nan, 3.0]) == (1.0, 3.0)  # a run with no value is not a seed
    assert stats.median_ci([1.0, 2.0, 3.0, 4.0, 5.0], seed=1) == stats.median_ci([1.0, 2.0, 3.0, 4.0, 5.0], seed=1)


def test_a_median_whose_interval_straddles_the_baseline_is_not_judged():
    rows = [{"algo": a, "seed": i, "scenario": sc, "success": True, "path_length_m": v, "avg_impassability_pct": 1.0,
             "max_impassability_pct": 50.0, "n_steps": 300, "collision_steps": 0}
            for a, vals in (("sac", (20.0, 22.0, 40.0, 41.0)), ("ppo", (10.0, 11.0, 12.0, 13.0)))
            for i, v in enumerate(vals) for sc in ("1", "2")]
    df = pd.DataFrame(rows)
    base = {(s, "path_length_m"): {"weighted_astar": 35.0} for s in ("1", "2")}
    t1 = results.table1(df, base, algos=("sac", "ppo"))
    path = results.check_claims(t1, algos=("sac", "ppo"))["paths_shorter_than_wastar"]
    # SAC's median (31 m) is below W-A*'s 35 m but its interval (about 21-40.5 m) is not: SAC is not judged; PPO's
    # (10-13 m) is wholly below: the claim holds where it can be judged
    assert path.values["S1 SAC"] == 31.0 and path.values["S1 SAC CI low"] < 35.0 < path.values["S1 SAC CI high"]
    assert path.holds is True and path.status == "partial" and path.unjudged == ("S1 SAC", "S2 SAC")
    assert "interval straddles W-A*'s or fewer than 3 seeds, not judged: S1 SAC, S2 SAC" in path.detail
    base = {(s, "path_length_m"): {"weighted_astar": 12.5} for s in ("1", "2")}  # PPO's interval straddles it
    path = results.check_claims(results.table1(df, base, algos=("ppo",)), algos=("ppo",))["paths_shorter_than_wastar"]
    assert path.holds is None and path.status == "cannot judge"
    base = {(s, "path_length_m"): {"weighted_astar": 5.0} for s in ("1", "2")}  # every interval above: does not hold
    path = results.check_claims(results.table1(df, base, algos=("sac", "ppo")),
                                algos=("sac", "ppo"))["paths_shorter_than_wastar"]
    assert path.holds is False and path.status == "does not hold"


def test_findings_read_the_table():
    df = _df()
    base = {(s, m): {"weighted_astar": w} for s in ("1", "2")
            for m, w in (("path_length_m", 100.0), ("max_impassability_pct", 30.0), ("avg_impassability_pct", 5))}
    t1 = results.table1(df, base)
    speed = pd.DataFrame({"r_zero_lag": [0.3, -0.1, 0.2, 0.4, -0.5, 0.1]})
    found = results.check_claims(t1, results.success_table(df), speed)
    assert list(found) == list(paper.CLAIMS)  # every claim of the paper, in its order
    paths = found["paths_shorter_than_wastar"]
    # medians over seeds 0-3 (offsets 0, 1, 2, 3): SAC 26.5 / 36.5, TD3 24.5 / 34.5, PPO 25.5 / 35.5 m < 100 m
    assert paths.holds is True
    assert _medians(paths) == {"S1 SAC": 26.5, "S1 W-A*": 100.0, "S1 TD3": 24.5, "S1 PPO": 25.5,
                               "S2 SAC": 36.5, "S2 W-A*": 100.0, "S2 TD3": 34.5, "S2 PPO": 35.5}
    # every median comes with its interval, which holds it (the seeds' values 25-28 bound it)
    assert 25.0 <= paths.values["S1 SAC CI low"] <= 26.5 <= paths.values["S1 SAC CI high"] <= 28.0
    assert "S1 SAC 26.50 [95 % CI" in paths.detail and "4 seeds] vs 100.00 m" in paths.detail
    peaks = found["peaks_above_wastar"]
    assert peaks.holds is True and peaks.values["S1 SAC"] == 41.5 and peaks.values["S1 W-A*"] == 30.0
    # PPO is in the middle on path length (SAC 26.5 > PPO 25.5 > TD3 24.5) and ties the others on impassability:
    # a tie is reported as one, never broken by the order of a list, so the claim holds where judged (partial)
    middle = found["ppo_in_the_middle"]
    assert middle.holds is True and middle.status == "partial" and len(middle.unjudged) == 4
    assert "PPO in the middle on 2 of 2 (scenario, metric) cells; tied with another agent on" in middle.detail
    assert middle.values["S1 path_length_m PPO"] == 25.5
    steps = found["ppo_fewest_steps"]  # every agent takes the same 315 steps (median of 300-330)
    assert steps.holds is False and steps.values == {f"S{s} {a}": 315.0 for s in "12" for a in ("PPO", "SAC", "TD3")}
    reversal = found["safety_reversal"]  # the same avg impassability: the intervals overlap, nothing to judge
    assert reversal.holds is None and reversal.status == "cannot judge"
    assert _medians(reversal) == {f"S{s} {a}": 11.5 for s in "12" for a in ("SAC", "TD3")}
    assert found["speed_follows_terrain"].holds is True and found["speed_follows_terrain"].values["positive"] == 4
    rows = results.findings(t1, results.success_table(df), speed)
    assert rows[0] == {"claim": paper.CLAIMS["paths_shorter_than_wastar"][0], "paper": "holds in both scenarios",
                       "status": "holds", "detail": paths.detail}
    assert {r["status"] for r in rows} <= set(results.STATUSES)
    assert found["speed_follows_terrain"].status == "holds"


def test_the_papers_claims_quote_its_numbers():
    assert paper.CLAIMS["safety_reversal"][1] == "SAC 11.40 vs TD3 18.35 % (S1); 19.88 vs 13.80 % (S2)"
    assert paper.CLAIMS["ppo_fewest_steps"][1] == "291 vs 345 / 346 (S1); 281 vs 431 / 390 (S2)"
    assert paper.paper_value("2", "max_impassability_pct", "td3") == 57.36
    assert paper.paper_entry("2", "max_impassability_pct", "td3") == (57.36, 40.75, 69.92)
    assert paper.paper_value(1, "path_length_m", "straight_line") == 23.33
    assert paper.paper_value("1", "avg_impassability_pct", "straight_line") is None


def test_table1_and_findings_count_only_finished_runs():
    df = _df()
    td3 = df["algo"] == "td3"
    df.loc[td3, "success"] = False  # TD3 never finishes: its short "paths" are not routes
    df.loc[td3, "path_length_m"] = 5.0
    df.loc[(df["algo"] == "sac") & (df["seed"] == 3), "success"] = False
    t1 = results.table1(df, {})
    r = t1[(t1["scenario"] == "1") & (t1["metric"] == "path_length_m")].iloc[0]
    assert np.isnan(r["td3_median"]) and r["td3"] == "not finished (0/4)" and r["td3_seeds"] == 4
    # SAC seeds 0-2 only: 25, 26, 27 -> median 26
    assert r["sac_median"] == 26.0 and r["sac_n"] == 3 and r["sac"].endswith("(3/4 finished)")
    assert r["ppo"] == "25.50 [24.75-26.25]"  # 24, 25, 26, 27
    assert results.table1(df, {}, finished_only=False).iloc[0]["td3_median"] == 5.0
    base = {(s, m): {"weighted_astar": w} for s in ("1", "2")
            for m, w in (("path_length_m", 30.0), ("max_impassability_pct", 30.0), ("avg_impassability_pct", 5))}
    found = results.check_claims(results.table1(df, base), results.success_table(df))
    path = found["paths_shorter_than_wastar"]
    assert path.holds is False  # SAC/PPO on scenario 2 (36, 35.5 m) are longer than 30 m; TD3 is not judged
    assert _medians(path) == {"S1 SAC": 26.0, "S1 W-A*": 30.0, "S1 PPO": 25.5, "S2 SAC": 36.0, "S2 W-A*": 30.0,
                              "S2 PPO": 35.5}
    assert "not judged: S1 TD3, S2 TD3" in path.detail
    assert found["safety_reversal"].holds is None and np.isnan(found["safety_reversal"].values["S1 TD3"])
    assert found["safety_reversal"].status == "cannot judge"
    assert found["ppo_in_the_middle"].holds is None
    # where the judged parts hold and some cannot be judged, the claim is partial, not "holds"
    peaks = found["peaks_above_wastar"]
    assert peaks.unjudged == ("S1 TD3", "S2 TD3") and peaks.status == ("partial" if peaks.holds else "does not hold")
    steps = found["ppo_fewest_steps"]  # judged against SAC alone: PPO 315 (4 seeds) vs SAC 310 (seeds 0-2)
    assert steps.holds is False and steps.values == {"S1 PPO": 315.0, "S1 SAC": 310.0, "S2 PPO": 315.0,
                                                     "S2 SAC": 310.0}
    assert "speed_follows_terrain" not in found  # no speed summary given: not judged at all
    df["success"] = False  # nobody finishes (a smoke run): every claim is open, none raises
    found = results.check_claims(results.table1(df, base), results.success_table(df))
    assert {k: f.holds for k, f in found.items()} == {k: None for k in found} and len(found) == 5


def test_seeds_per_agent():
    assert results.seed_sets(["sac", "td3"], [0, 1]) == {"sac": [0, 1], "td3": [0, 1]}
    assert results.seed_sets(["sac", "td3"], {"sac": [0, 1, 2], "td3": [0]})["td3"] == [0]
    with pytest.raises(ValueError, match="no seeds given for td3"):
        results.seed_sets(["sac", "td3"], {"sac": [0]})
    assert "seeds [0, 1];" in results.provenance("quick", {"sac": [0, 1], "ppo": [0, 1]}, "map")
    line = results.provenance("quick", {"sac": [0, 1, 2], "td3": [0, 1]}, "map")
    assert "SAC [0, 1, 2], TD3 (paper settings) [0, 1]" in line


def test_torque_summary_counts_steps_at_the_clip():
    from types import SimpleNamespace

    spin = np.tile([-10.0, 10.0, -10.0, 10.0], (8, 1))
    mixed = np.zeros((4, 4))
    mixed[1] = [0.0, 9.5, 0.0, 0.0]
    mixed[2] = [0.0, 0.0, -10.0, 0.0]
    t = results.torque_summary({("td3", 0, "1"): SimpleNamespace(actions=spin),
                                ("ppo", 0, "1"): SimpleNamespace(actions=mixed)})
    td3, ppo = t.set_index("algo").loc["td3"], t.set_index("algo").loc["ppo"]
    assert td3["at_limit_pct"] == 100.0 and td3["mean_abs_torque"] == 10.0
    assert td3["mean_torque_fl"] == -10.0 and td3["mean_torque_fr"] == 10.0
    assert ppo["at_limit_pct"] == 25.0  # one of four steps has a torque at -10; 9.5 N m is not at the clip
    assert ppo["steps"] == 4 and list(t["seed"]) == [0, 0]


def test_fig5_box_plot_is_the_same_figure_for_the_same_data():
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vinepaper.analysis.plotting import plot_box_seeds

    def render():
        fig, ax = plt.subplots()
        plot_box_seeds(_df(), "path_length_m", order=["sac", "td3", "ppo"], ax=ax, reference={"W-A*": 27.0})
        points = [c.get_offsets() for c in ax.collections if len(c.get_offsets())]
        buf = io.BytesIO()
        fig.savefig(buf, format="png", metadata={"Software": None})
        plt.close(fig)
        return points, buf.getvalue()

    (p1, png1), (p2, png2) = render(), render()
    assert png1 == png2
    assert sum(len(p) for p in p1) == len(_df()) and all((a == b).all() for a, b in zip(p1, p2, strict=True))


def test_the_td3_variant_gets_its_own_labelled_column_and_stands_in_for_td3_in_the_claims():
    """Table 1 names "TD3 (paper settings)" and "TD3 (demonstrations + BC)" apart (the variant has no published
    column); stand_in judges the paper's TD3 claims on the variant, leaving the paper's numbers as they are."""
    df = _df()
    bc = df[df["algo"] == "td3"].assign(algo="td3_bc", path_length_m=lambda d: d["path_length_m"] + 100)
    df.loc[df["algo"] == "td3", "success"] = False  # the paper's TD3 finishes nothing
    df = pd.concat([df, bc], ignore_index=True)
    algos = ["sac", "td3", "td3_bc", "ppo"]
    t1 = results.table1(df, {}, algos)
    shown = results.table1_display(t1, algos)
    assert {"SAC", "TD3 (paper settings)", "TD3 (demonstrations + BC)", "PPO", "TD3 paper"} <= set(shown.columns)
    assert "TD3_BC paper" not in shown.columns
    assert shown.iloc[0]["TD3 (paper settings)"] == "not finished (0/4)"
    t_v, steps_v = results.stand_in(t1, results.success_table(df, algos))
    r = t_v[(t_v["scenario"] == "1") & (t_v["metric"] == "path_length_m")].iloc[0]
    assert r["td3_median"] == 124.5 and r["td3_n"] == 4 and r["paper_td3"] == t1.iloc[0]["paper_td3"]
    assert not any(c.startswith("td3_bc") for c in t_v.columns)
    assert set(steps_v["algo"]) == {"sac", "td3", "ppo"}
    found = results.check_claims(t_v, steps_v)
    assert found["ppo_in_the_middle"].holds is not None  # judged now that "TD3" has medians


def test_discover_finds_runs_or_the_committed_ones(tmp_path, monkeypatch):
    from vinepaper import paths

    monkeypatch.setattr(paths, "RUNS", tmp_path / "runs")
    root, seeds, note = results.discover("quick")  # nothing in runs/: the committed pretrained/quick/
    assert root == paths.PRETRAINED / "quick" and seeds["ppo"][:3] == [0, 1, 2] and "committed" in note
    run = tmp_path / "runs" / "quick" / "ppo-seed4"
    run.mkdir(parents=True)
    (run / "evaluation.json").write_text("{}")
    root, seeds, _ = results.discover("quick")
    assert root == tmp_path / "runs" / "quick" and seeds == {"ppo": [4]}
    with pytest.raises(FileNotFoundError, match="no evaluated runs of profile 'nope'"):
        results.discover("nope")
    monkeypatch.setattr(paths, "RUNS", tmp_path / "none")
    root, seeds, note = results.discover("quick", algos=["sac"], beside=["ppo@paper"])
    assert list(seeds) == ["sac", "ppo@paper"] and seeds["ppo@paper"] == results.evaluated(root, "ppo@paper")
    assert len(seeds["ppo@paper"]) >= 10 and note.endswith(f"; ppo@paper: committed seeds {seeds['ppo@paper']}")


def test_an_agent_of_another_profile_reads_its_committed_runs():
    """``"ppo@paper"``: PPO at the paper's protocol, from pretrained/paper/, beside a profile's own agents."""
    from vinepaper import paths
    from vinepaper.analysis import results
    from vinepaper.analysis.plotting import agent_label

    assert results.split_agent("ppo@paper") == ("ppo", "paper") and results.split_agent("sac") == ("sac", None)
    assert results.run_path("runs/quick", "ppo@paper", 3) == paths.PRETRAINED / "paper" / "ppo-seed3"
    assert results.run_path("runs/quick", "ppo", 3) == Path("runs/quick/ppo-seed3")
    seeds = results.evaluated(paths.PRETRAINED / "quick", "ppo@paper")
    assert seeds and seeds == sorted(int(p.parent.name.rsplit("seed", 1)[1])
                                     for p in (paths.PRETRAINED / "paper").glob("ppo-seed*/evaluation.json"))
    df = results.collect(paths.PRETRAINED / "quick", ["ppo@paper"], {"ppo@paper": seeds[:1]})
    assert set(df["algo"]) == {"ppo@paper"} and len(df) == 2
    assert agent_label("ppo@paper") == "PPO (paper protocol)"
    t1 = results.table1(df, None, ["ppo@paper"])
    # the paper's own PPO values stand beside it: it is the paper's protocol
    row = t1[(t1["scenario"] == "1") & (t1["metric"] == "path_length_m")].iloc[0]
    assert row["paper_ppo@paper"] == results.paper_value("1", "path_length_m", "ppo")


def test_a_table_records_its_commit_and_a_regeneration_that_changes_no_number_leaves_it_alone(tmp_path,
                                                                                            monkeypatch):
    import pandas as pd

    from vinepaper import provenance
    from vinepaper.analysis.tables import save_table

    df = pd.DataFrame({"a": [1.0, 2.5], "b": ["x", "y"]})
    try:
        monkeypatch.setenv("VINEPAPER_COMMIT", "1" * 40)
        monkeypatch.setenv("VINEPAPER_DIRTY", "0")
        provenance.git_state.cache_clear()
        _, md = save_table(df, "t", tmp_path, note="profile quick")
        first = md.read_text()
        assert first.startswith("profile quick · made by commit 1111111\n\n| a | b |")
        monkeypatch.setenv("VINEPAPER_COMMIT", "2" * 40)
        provenance.git_state.cache_clear()
        save_table(df, "t", tmp_path, note="profile quick")
        assert md.read_text() == first  # same numbers: the first commit that made them stays recorded
        save_table(df.assign(a=[1.0, 2.6]), "t", tmp_path, note="profile quick")
        assert "made by commit 2222222\n" in md.read_text() and "2.60" in md.read_text()
        monkeypatch.setenv("VINEPAPER_DIRTY", "1")
        provenance.git_state.cache_clear()
        save_table(df, "u", tmp_path)
        assert (tmp_path / "u.md").read_text().startswith("made by commit 2222222 (dirty)\n\n")
    finally:
        provenance.git_state.cache_clear()


def test_table1_rounds_the_straight_line_once():
    """The straight line through scenario 1's waypoints is 23.3347 m: Table 1 says 23.33 m, as the paper does (a
    baselines table rounded to three decimals first made it 23.335, then 23.34)."""
    import pandas as pd

    from vinepaper import paths

    base = pd.read_csv(paths.FIGURES / "03_table1_baselines_vs_paper.csv", dtype={"scenario": str})
    straight = base[(base["method"] == "straight_line") & (base["scenario"] == "1")]["vinepaper"].iloc[0]
    assert f"{straight:.2f}" == "23.33"


def test_every_committed_figure_has_a_caption():
    from vinepaper import paths
    from vinepaper.analysis.captions import caption

    figures = sorted(p.name for p in paths.FIGURES.glob("*") if p.suffix in (".png", ".gif"))
    assert figures and [f for f in figures if not caption(f)] == []
    stem = paths.RunId("quick", "sac_nomem", 3).figure_stem  # notebook 04's name for the run's curve
    assert stem == "04_train_quick_sac_nomem_seed3"
    assert caption(f"{stem}.png").startswith("Learning curve of one training run")
    assert caption("no_such_figure.png") == ""


def test_seeds_a_setting_was_chosen_on_are_set_apart_and_the_map_is_not_changed():
    seed_map = {"td3_bc": [0, 1, 2], "sac": [0, 1]}
    kept, apart, note = results.set_apart(seed_map, {"td3_bc": [0, 7], "ppo": [0]})
    assert kept == {"td3_bc": [1, 2], "sac": [0, 1]} and apart == {"td3_bc": [0]}
    assert note == "td3_bc: seeds [0] reported apart (a setting was chosen on them)"
    assert seed_map == {"td3_bc": [0, 1, 2], "sac": [0, 1]}
    assert results.set_apart(seed_map, None) == (seed_map, {}, "")
