"""The results pipeline (workflow/Snakefile) end to end at the smoke profile: every notebook executed, every
figure and table produced, nothing rerun when nothing changed, only the affected steps after one input
changes, the same DAG through a cluster executor, and the figures' data against the results table."""

import json
import os
import re
import shutil
import time

import numpy as np
import pandas as pd
import pytest

from vinepaper.analysis import stats
from vinepaper.experiments import pipeline

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("pipeline")]  # one worker builds the smoke fixture

NOTEBOOKS = ["01_robot_model", "02_mdp", "03_baselines", "04_train-sac-seed0", "04_train-td3-seed0",
             "04_train-td3_bc-seed0", "04_train-ppo-seed0", "05_evaluate-sac-seed0", "05_evaluate-td3-seed0",
             "05_evaluate-td3_bc-seed0", "05_evaluate-ppo-seed0", "06_results", "07_generalisation", "08_beyond"]
FIGURES = ["fig1_map.png", "fig2_window_hitbox.png", "fig3_trajectories_scenario1.png",
           "fig3_trajectories_scenario2.png", "fig4_speed_impassability.png", "fig4_lagged_correlation.png",
           "fig5_metrics_over_seeds.png",
           "fig6_training_curves.png", "stats_iqm.png", "anim_sac_scenario1.gif", "anim_td3_scenario1.gif",
           "anim_ppo_scenario1.gif", "anim_td3_bc_scenario1.gif", "table1.csv", "table1.md", "table1_numbers.csv",
           "scores.csv",
           "stats_iqm.csv", "stats_probability_of_improvement.csv", "findings.md", "findings_td3_variant.md",
           "03_baselines_metrics.csv",
           "torques.csv", "benchmark_legs_finished.csv", "benchmark_legs_finished_summary.md", "benchmark_hybrid.csv",
           "benchmark_metrics_vs_wastar.csv", "benchmark_gallery_synthetic.png", "benchmark_legs_finished.png",
           "benchmark_hybrid_k_sweep.png", "benchmark_planners.csv", "findings_generalisation.md",
           "beyond_summary.csv", "beyond_pareto.png", "findings_beyond.md"]


def _dirs(root):
    return {"out": root / "build", "runs": root / "runs", "figures": root / "figures", "workdir": root / "work"}


def _run(root, *extra, **kw):
    # the smoke fixture's steps depend on library modules looked up in a copy of the package (edited by one test
    # below), so that no test writes into the working tree while others run
    code = {"code": str(root / "code")} if (root / "code").exists() else {}
    done = pipeline.run_pipeline(profile="smoke", map_source="synthetic", cores=2, capture=True, log=lambda *_: None,
                                 extra=extra, settings=code, **{**_dirs(root), **kw})
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done.stdout + done.stderr


def _planned(root, **kw) -> dict[str, int]:
    """The jobs a dry run would execute, by rule."""
    text = _run(root, "--dry-run", **kw)
    if "Nothing to be done" in text:
        return {}
    table = text[text.index("Job stats:"):]
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\w+)\s+(\d+)$", table, re.M)
            if m.group(1) not in ("total", "job")}


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    root = tmp_path_factory.mktemp("pipeline")
    shutil.copytree(pipeline.paths.PACKAGE, root / "code", ignore=shutil.ignore_patterns("__pycache__"))
    t0 = time.perf_counter()
    _run(root)
    return root, time.perf_counter() - t0


def test_smoke_pipeline_executes_every_notebook_and_writes_every_figure(smoke):
    root, wall = smoke
    d = _dirs(root)
    for name in NOTEBOOKS:
        assert (d["out"] / "notebooks" / f"{name}.ipynb").exists(), name
    for name in FIGURES:
        f = d["figures"] / name
        assert f.exists() and f.stat().st_size > 0, name
    assert "SYNTHETIC" in (d["figures"] / "table1.md").read_text()  # every table says which map it used
    assert wall < 600


def test_nothing_reruns_when_nothing_changed_and_only_the_affected_steps_after_a_change(smoke):
    root, _ = smoke
    assert _planned(root) == {}
    policy = _dirs(root)["runs"] / "smoke" / "ppo-seed0" / pipeline.paths.POLICY_FILE
    later = time.time() + 5
    os.utime(policy, (later, later))
    assert _planned(root) == {"evaluate": 1, "benchmark": 1, "perturb": 1, "validate": 1, "fresh": 1, "results": 1,
                              "generalisation": 1, "beyond": 1, "site": 1, "all": 1}
    nb = pipeline.paths.NOTEBOOKS / "06_results.ipynb"
    out = _dirs(root)["out"] / "notebooks" / "06_results.ipynb"
    assert nb.stat().st_mtime < out.stat().st_mtime  # (an edited results notebook would rerun results only)


def test_editing_a_library_module_reruns_the_steps_that_report_its_numbers(smoke):
    root, _ = smoke
    _run(root)  # bring the previous test's change up to date
    for module, expected in (("analysis/stats.py", {"results": 1, "site": 1, "all": 1}),
                             ("sim/metrics.py", {"evaluate": 4, "benchmark": 4, "perturb": 4, "validate": 4,
                                                 "fresh": 4, "results": 1, "generalisation": 1, "beyond": 1, "site": 1,
                                                 "all": 1}),
                             ("sim/validation.py", {"validate": 4, "generalisation": 1, "beyond": 1, "site": 1,
                                                    "all": 1}),
                             ("experiments/perturbed.py", {"perturb": 4, "results": 1, "site": 1, "all": 1}),
                             ("experiments/site.py", {"site": 1, "all": 1})):
        # content decides, not time: a touch or a comment is no edit, a line of code is; then the file goes back
        # byte for byte and with its old modification time (in the package's copy: see _run)
        path = root / "code" / module
        text, before = path.read_bytes(), path.stat()
        try:
            later = time.time() + 5
            path.write_bytes(text + b"# a comment, and a docstring-free layout change\n\n")
            os.utime(path, (later, later))
            assert _planned(root) == {}, module
            path.write_bytes(text + b"_AN_EDIT = 1\n")
            os.utime(path, (later, later))
            assert _planned(root) == expected, module
        finally:
            path.write_bytes(text)
            os.utime(path, ns=(before.st_atime_ns, before.st_mtime_ns))


def test_committed_runs_with_current_results_are_installed_not_computed_and_an_edit_rederives_them(smoke, tmp_path):
    """A clone with committed runs (here: the smoke runs published into a pretrained folder) installs them whole in
    one step; touching every committed file changes nothing; editing a module their evaluation reads re-derives
    exactly those runs, and the message names the module."""
    from vinepaper.experiments.pretrained import publish

    root, _ = smoke
    runs = _dirs(root)["runs"] / "smoke"
    pre = tmp_path / "pretrained"
    for run in sorted(runs.glob("*-seed*")):
        publish(run, pre / "smoke" / run.name)
    clone = tmp_path / "clone"
    shutil.copytree(root / "code", clone / "code")
    kw = {"settings": {"code": str(clone / "code"), "pretrained": str(pre)}}

    def planned(**extra):
        done = pipeline.run_pipeline(profile="smoke", map_source="synthetic", cores=2, capture=True,
                                     log=lambda *_: None, extra=("--dry-run",), **_dirs(clone), **kw, **extra)
        assert done.returncode == 0, done.stderr[-3000:]
        table = (done.stdout + done.stderr)[(done.stdout + done.stderr).index("Job stats:"):]
        jobs = {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\w+)\s+(\d+)$", table, re.M)
                if m.group(1) not in ("total", "job")}
        return jobs, done.stderr

    jobs, _ = planned()
    assert jobs.get("install") == 1 and not {"train", "evaluate", "benchmark"} & set(jobs), jobs
    done = pipeline.run_pipeline(profile="smoke", map_source="synthetic", cores=2, capture=True, log=lambda *_: None,
                                 extra=("install",), **_dirs(clone), **kw)
    assert done.returncode == 0, done.stderr[-3000:]
    for run in sorted(runs.glob("*-seed*")):
        for name in ("evaluation.json", "benchmark.csv.gz", pipeline.paths.POLICY_FILE):
            assert (_dirs(clone)["runs"] / "smoke" / run.name / name).read_bytes() == (run / name).read_bytes()
    jobs, _ = planned()
    assert "install" not in jobs and not {"train", "evaluate", "benchmark"} & set(jobs), jobs
    later = time.time() + 5
    for f in [*pre.rglob("*"), *(clone / "code").rglob("*.py")]:
        os.utime(f, (later, later))
    jobs, _ = planned()
    assert "install" not in jobs and not {"train", "evaluate", "benchmark"} & set(jobs), jobs
    metrics = clone / "code" / "sim" / "metrics.py"
    metrics.write_bytes(metrics.read_bytes() + b"_AN_EDIT = 1\n")
    jobs, err = planned()
    assert jobs.get("evaluate") == 4 and jobs.get("benchmark") == 4 and jobs.get("train") == 4, jobs
    assert "install" not in jobs and "vinepaper/sim/metrics.py changed since it was computed" in err


def test_figures_data_match_the_results_table(smoke):
    root, _ = smoke
    fig = _dirs(root)["figures"]
    scores = pd.read_csv(fig / "scores.csv", dtype={"scenario": str})
    t1 = pd.read_csv(fig / "table1_numbers.csv", dtype={"scenario": str}, comment=None, skiprows=0)
    for r in t1.to_dict("records"):
        for algo in ("sac", "td3", "ppo"):
            sub = scores[(scores["algo"] == algo) & (scores["scenario"] == r["scenario"])]
            med, q25, q75 = stats.median_iqr(sub[sub["success"]][r["metric"]])  # Table 1 counts finished runs
            assert r[f"{algo}_n"] == sub["success"].sum() and r[f"{algo}_seeds"] == len(sub)
            assert np.allclose([med, q25, q75], [r[f"{algo}_median"], r[f"{algo}_q25"], r[f"{algo}_q75"]],
                               equal_nan=True)
    base = pd.read_csv(fig / "03_table1_baselines_vs_paper.csv", dtype={"scenario": str})
    wa = base[(base["method"] == "weighted_astar")].set_index(["scenario", "metric"])["vinepaper"]
    for r in t1.to_dict("records"):
        assert np.isclose(r["weighted_astar"], wa[(r["scenario"], r["metric"])])


def test_the_same_pipeline_runs_through_a_cluster_executor(smoke, tmp_path):
    root, _ = smoke
    queue = tmp_path / "queue"
    os.environ["VINEPAPER_QUEUE_DIR"] = str(queue)
    try:
        target = str(tmp_path / "runs" / "smoke" / "ppo-seed0" / "evaluation.json")
        _run(tmp_path, "--executor", "cluster-generic",
             "--cluster-generic-submit-cmd", str(pipeline.paths.ROOT / "workflow/local-queue/submit.sh"),
             "--cluster-generic-status-cmd", str(pipeline.paths.ROOT / "workflow/local-queue/status.sh"),
             "--jobs", "2", "--latency-wait", "10", "--", target,
             algos=["ppo"])
    finally:
        os.environ.pop("VINEPAPER_QUEUE_DIR", None)
    assert (tmp_path / "runs" / "smoke" / "ppo-seed0" / "evaluation.json").exists()
    jobs = sorted(queue.glob("*.rc"))
    assert len(jobs) == 2 and all(f.read_text().strip() == "0" for f in jobs)  # train and evaluate, queued


def test_results_notebook_summarises_a_single_agent(smoke, tmp_path):
    # an ablation profile may train one agent only: no pairwise statistics, everything else as usual
    root, _ = smoke
    d = _dirs(root)
    out = tmp_path / "figures"
    pipeline.execute(pipeline.paths.NOTEBOOKS / "06_results.ipynb", tmp_path / "06.ipynb",
                     {"profile": "smoke", "map_source": "synthetic", "runs_dir": str(d["runs"]),
                      "figures_dir": str(out),
                      "baselines_table": str(d["figures"] / "03_table1_baselines_vs_paper.csv"),
                      "algos": ["ppo"], "animate": False, "bootstrap_reps": 50}, log=lambda *_: None)
    t1 = pd.read_csv(out / "table1_numbers.csv", comment=None)
    assert {"ppo_median", "ppo_n"} <= set(t1.columns) and "sac_median" not in t1.columns
    assert (out / "fig5_metrics_over_seeds.png").exists() and (out / "torques.csv").exists()
    assert len((out / "stats_probability_of_improvement.csv").read_text().strip().splitlines()) <= 1  # no pairs


def test_paths_with_spaces_and_semicolons_stay_one_argument(tmp_path):
    """A repository and output paths that contain a space and a ';': the pipeline's commands keep each path one
    argument (Snakefile quoting), so the step runs and nothing after the ';' runs as a command."""
    import subprocess
    import sys

    repo = tmp_path / "my repo;x"
    for part in ("vinepaper", "notebooks", "workflow", "data"):
        shutil.copytree(pipeline.paths.ROOT / part, repo / part,
                        ignore=shutil.ignore_patterns("__pycache__", "*.jpg", ".ipynb_checkpoints"))
    figures = tmp_path / "figs;touch INJECTED;true"
    out = tmp_path / "out dir"
    code = ("import sys; sys.argv = ['x'] + sys.argv[1:]; from vinepaper.experiments import pipeline as p; "
            "d = p.run_pipeline(profile='smoke', map_source='synthetic', cores=1, capture=True, log=lambda *_: None, "
            f"out={str(out)!r}, figures={str(figures)!r}, runs={str(tmp_path / 'runs')!r}, "
            f"workdir={str(tmp_path / 'work')!r}, extra=['--forcerun', 'robot_model', '--until', 'robot_model']); "
            "print(d.stdout[-2000:], d.stderr[-3000:]); sys.exit(d.returncode)")
    env = {**os.environ, "PYTHONPATH": str(repo)}
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert str(repo / "notebooks") in r.stdout + r.stderr  # the copy's notebooks ran, not the working tree's
    assert (out / "notebooks" / "01_robot_model.ipynb").exists() and list(figures.glob("*.png"))
    assert not list(tmp_path.rglob("INJECTED")) and not (pipeline.paths.ROOT / "INJECTED").exists()


def _start(root, log):
    """The pipeline (PPO only) in a process of its own, as a user's terminal would run it."""
    import json
    import subprocess
    import sys

    kw = {k: str(v) for k, v in _dirs(root).items()}
    # a terminal's Ctrl-C raises KeyboardInterrupt; a test suite started in the background (`cmd &`) inherits
    # SIGINT ignored, and Python keeps an ignored SIGINT ignored, so the process restores the terminal's handler
    code = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "from vinepaper.experiments import pipeline as p; "
            "sys.exit(p.run_pipeline(profile='smoke', map_source='synthetic', cores=2, algos=['ppo'], "
            f"**{json.dumps(kw)}))")
    return subprocess.Popen([sys.executable, "-c", code], stdout=open(log, "w"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def _wait_for(path_glob_root, pattern, timeout=300):
    t0 = time.perf_counter()
    while not list(path_glob_root.rglob(pattern)):
        assert time.perf_counter() - t0 < timeout, f"no {pattern} after {timeout} s"
        time.sleep(0.5)


def test_an_interrupted_pipeline_continues_with_the_same_command(smoke, tmp_path):
    """Ctrl-C (SIGINT) and a kill of everything (SIGKILL) at two points; the same command then finishes, with the
    same runs and evaluations as the uninterrupted pipeline."""
    import signal

    ref, _ = smoke
    root = tmp_path / "cut"
    # 1. Ctrl-C while the first notebooks run: the runner forwards it, Snakemake stops its jobs, exit 130
    p = _start(root, tmp_path / "1.log")
    _wait_for(root, "*.ipynb.*partial*", timeout=120)
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=120) == 130, (tmp_path / "1.log").read_text()[-3000:]
    # 2. everything killed (a crash) while the agent trains: the lock and the incomplete markers stay behind
    p = _start(root, tmp_path / "2.log")
    _wait_for(root / "runs", "episodes.csv", timeout=300)
    pid = int((root / "work" / ".snakemake" / pipeline.PIDFILE).read_text())
    for group in (os.getpgid(pid), os.getpgid(p.pid)):
        os.killpg(group, signal.SIGKILL)
    p.wait(timeout=30)
    assert list((root / "work" / ".snakemake" / "locks").iterdir())  # a stale lock is left
    # 3. the same command finishes
    p = _start(root, tmp_path / "3.log")
    assert p.wait(timeout=900) == 0, (tmp_path / "3.log").read_text()[-3000:]
    for rel in ("runs/smoke/ppo-seed0/episodes.csv", "runs/smoke/ppo-seed0/eval.csv",
                "runs/smoke/ppo-seed0/evaluation.json", "figures/03_baselines_metrics.csv"):
        if rel.endswith("metrics.csv"):  # the planners' runtimes differ run to run
            a, b = pd.read_csv(ref / rel), pd.read_csv(root / rel)
            cols = [c for c in a.columns if "time" not in c and "runtime" not in c]
            pd.testing.assert_frame_equal(a[cols], b[cols])
        elif rel.endswith("evaluation.json"):  # the two clones are two commits: all but the commit is the same
            a, b = (json.loads((d / rel).read_text()) for d in (ref, root))
            assert a["provenance"].pop("commit") != "unknown" and b["provenance"].pop("commit") != "unknown"
            assert a == b, rel
        else:
            assert (root / rel).read_bytes() == (ref / rel).read_bytes(), rel
    assert "Nothing to be done" in _run(root, "--dry-run", algos=["ppo"])


def test_executed_notebooks_keep_their_figures_and_the_site_holds_every_page(smoke):
    """The pipeline's executed copies hold their figures inline (the kernel draws with the inline backend, not
    Agg), and its site step renders each into a page stamped with profile, map and seeds."""
    import json

    import nbformat

    root, _ = smoke
    d = _dirs(root)
    for name in NOTEBOOKS:
        nb = nbformat.read(d["out"] / "notebooks" / f"{name}.ipynb", as_version=4)
        assert any("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", [])), name
    site = d["out"] / "site"
    meta = json.loads((site / "site.json").read_text())
    assert sorted(meta["pages"]) == sorted(NOTEBOOKS) and meta["profile"] == "smoke" and meta["map"] == "synthetic"
    stamp = "profile smoke · map synthetic · seeds sac 0; td3 0; td3_bc 0; ppo 0"
    for name in NOTEBOOKS:
        page = (site / "notebooks" / f"{name}.html").read_text()
        assert stamp in page and "data:image/png;base64," in page, name
        assert "<script src=" not in page and "cdnjs" not in page and "mathjax" not in page.lower(), name
    index = (site / "index.html").read_text()
    assert stamp in index and "Table 1" in index and all(f"notebooks/{n}.html" in index for n in NOTEBOOKS)
    assert set(meta["figures"]) >= {f for f in FIGURES if f.endswith((".png", ".gif"))}
    assert "<math" in (site / "notebooks" / "01_robot_model.html").read_text()  # TeX arrives as MathML
    # no absolute path of the machine that built it, and no raw TeX outside code, on any page
    for page in sorted(site.rglob("*.html")):
        html = page.read_text()
        assert str(root) not in html and str(pipeline.paths.ROOT) not in html, page.name
        prose = re.sub(r"<(code|pre|script|style)\b.*?</\1>", "", html, flags=re.S)
        prose = re.sub(r'src="data:[^"]*"', "", prose)
        assert not re.search(r"(?<![\w$\\])\$[^$\s<>][^$<>\n]{0,80}\$(?![\w$])", prose), page.name


#: a page's text outside code, preformatted outputs and MathML (where TeX and paths would show to a reader)
_PROSE_TEXT = """() => { const b = document.body.cloneNode(true);
  b.querySelectorAll('code, pre, script, style, math, .vp-output-text').forEach(e => e.remove());
  return b.textContent; }"""


def test_site_renders_in_a_real_browser(smoke):
    """Headless Chromium loads the index and every notebook page from a local server: every <img> renders
    (naturalWidth > 0), and the console shows no errors (no request leaves the machine)."""
    from browser import broken_images, browser_page, serve

    root, _ = smoke
    site = _dirs(root)["out"] / "site"
    with serve(site) as base, browser_page() as (page, problems):
        page.goto(f"{base}/index.html")
        assert broken_images(page) == [] and page.evaluate("document.images.length") >= 10
        links = page.eval_on_selector_all("a[href^='notebooks/']", "as => as.map(a => a.getAttribute('href'))")
        assert sorted(links) == sorted([f"notebooks/{n}.html" for n in NOTEBOOKS]
                                       + ["notebooks/runs.html", "notebooks/campaign.html"])
        for link in ["index.html", *links]:
            page.goto(f"{base}/{link}")
            if link != "notebooks/campaign.html":  # (the campaign page is a table)
                assert page.evaluate("document.images.length") > 0, link
            assert broken_images(page) == [], link
            assert "profile smoke" in page.inner_text(".vp-stamp"), link
            # no absolute path of the machine that built it, no TeX left raw outside code
            shown = page.evaluate(_PROSE_TEXT)
            assert str(root) not in page.content() and str(pipeline.paths.ROOT) not in page.content(), link
            assert not re.search(r"(?<![\w.:/])/(?:tmp|root|home|work)/", shown), link
            assert not re.search(r"\$[^$\s][^$]*\$", shown), (link, re.search(r"\$[^$\s][^$]*\$", shown))
        page.goto(f"{base}/notebooks/runs.html")  # every run's page links to its executed notebooks
        for link in page.eval_on_selector_all("a[href$='.html']", "as => as.map(a => a.getAttribute('href'))"):
            assert page.goto(f"{base}/notebooks/{link}").ok, link
        page.goto(f"{base}/index.html")  # the documentation pages, and every link between them
        docs = page.eval_on_selector_all("a[href^='docs/']", "as => as.map(a => a.getAttribute('href'))")
        assert {"docs/model.html", "docs/pipeline.html", "docs/architecture.html"} <= set(docs)
        for doc in docs:
            assert page.goto(f"{base}/{doc}").ok and "profile smoke" in page.inner_text(".vp-stamp"), doc
            for link in page.eval_on_selector_all("a[href]", "as => as.map(a => a.getAttribute('href'))"):
                if not link.startswith(("http", "#", "mailto:")) and ".html" in link:
                    assert page.goto(f"{base}/docs/{link.split('#')[0]}").ok, (doc, link)
                    page.goto(f"{base}/{doc}")
        assert problems == []


def test_a_site_built_by_hand_stamps_the_runs_it_shows(smoke, tmp_path, capsys):
    """`vinepaper site` without --seeds reads the agents and seeds from the executed training notebooks; a
    missing build is one line and exit 2."""
    from vinepaper.experiments.cli import main

    root, _ = smoke
    d = _dirs(root)
    args = ["site", "--profile", "smoke", "--map", "synthetic", "--notebooks", str(d["out"] / "notebooks"),
            "--figures", str(d["figures"]), "--out", str(tmp_path / "site")]
    assert main(args) == 0
    assert "seeds sac 0; td3 0; td3_bc 0; ppo 0" in (tmp_path / "site" / "index.html").read_text()
    assert main(["site", "--profile", "smoke", "--notebooks", str(tmp_path / "none")]) == 2
    assert "no executed notebooks" in capsys.readouterr().err


def test_a_failed_step_keeps_its_partial_notebook_under_a_failed_name_and_says_where_it_stopped(tmp_path, capfd):
    import nbformat

    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("x = 1", metadata={"tags": ["parameters"]}),
                nbformat.v4.new_code_cell("print('before the error', x)"),
                nbformat.v4.new_code_cell("raise ValueError('the step broke here')")]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    src, dst = tmp_path / "step.ipynb", tmp_path / "out" / "step.ipynb"
    nbformat.write(nb, src)
    assert pipeline.main(["run", str(src), str(dst), "-p", "x", "2"]) == 1
    err = capfd.readouterr().err
    assert "step.ipynb failed at In [4] (ValueError: the step broke here)" in err and "step.ipynb.failed" in err
    assert "Kernel is running over TCP" not in err  # the kernel talks over local sockets
    assert not dst.exists()  # never mistaken for a finished notebook
    kept = nbformat.read(dst.with_name("step.ipynb.failed"), as_version=4)
    assert "before the error 2" in str([c.get("outputs") for c in kept.cells])  # what ran before the error
    nb.cells = nb.cells[:2]
    nbformat.write(nb, src)
    assert pipeline.main(["run", str(src), str(dst)]) == 0
    assert dst.exists() and not dst.with_name("step.ipynb.failed").exists()
    from nbformat.sign import NotebookNotary

    assert NotebookNotary().check_signature(nbformat.read(dst, as_version=4))  # JupyterLab opens it trusted


def test_a_profiles_mapping_parameter_reaches_its_notebook_whole(tmp_path):
    """Notebook parameters from data/profiles.json that are JSON mappings (quick: 06's ``apart``) keep their braces
    through the Snakefile's shell command (a brace there is a Snakemake wildcard unless doubled)."""
    done = pipeline.run_pipeline(profile="quick", map_source="synthetic", cores=1, capture=True, log=lambda *_: None,
                                 extra=("--dry-run", "--printshellcmds"), **_dirs(tmp_path))
    text = done.stdout + done.stderr
    assert done.returncode == 0, text[-2000:]
    assert """-p apart '{"td3_bc": [0]}'""" in text
