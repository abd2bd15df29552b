"""Hostile inputs: files and arguments crafted to run code or exhaust the machine are refused, and nothing is
written. Each test reproduces an attack and would fail without the defence it checks."""

from __future__ import annotations

import base64
import json
import pickle
import zipfile

import pytest


class _Payload:
    """Unpickling this writes ``marker``: what a crafted policy.zip can do to whoever reads it."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return exec, (f"open({self.marker!r}, 'w').write('code ran')",)


def _crafted_zip(path, marker):
    data = {"policy_class": {":type:": "<class 'abc.ABCMeta'>",
                             ":serialized:": base64.b64encode(pickle.dumps(_Payload(marker))).decode()}}
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps(data))
    return path


def test_the_crafted_zip_runs_code_when_unpickled(tmp_path):
    """The attack is real: SB3's zip reader runs the payload (so the tests below could fail)."""
    from stable_baselines3.common.save_util import load_from_zip_file

    marker = tmp_path / "marker"
    try:
        load_from_zip_file(_crafted_zip(tmp_path / "policy.zip", marker), device="cpu")
    except Exception:  # noqa: BLE001 - what happens after the payload ran does not matter
        pass
    assert marker.read_text() == "code ran"


def test_publish_never_unpickles_a_run_policy_zip(tmp_path, capsys):
    from vinepaper.experiments.cli import main

    run = tmp_path / "runs" / "smoke" / "sac-seed0"
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"args": {"algo": "sac"}}))
    marker = tmp_path / "marker"
    _crafted_zip(run / "policy.zip", marker)
    before = {p: p.read_bytes() for p in run.iterdir()}
    pre = tmp_path / "pre"
    rc = main(["publish", "--profile", "smoke", "--runs-dir", str(tmp_path / "runs"), "--to", str(pre)])
    err = capsys.readouterr().err
    assert rc == 2
    assert not marker.exists()  # the payload never ran
    assert "convert-policy" in err and "--trusted" in err  # the message names the one way that unpickles
    assert not pre.exists()  # nothing published
    assert {p: p.read_bytes() for p in run.iterdir()} == before  # nothing converted in place


def test_publish_function_refuses_a_zip_only_run(tmp_path):
    from vinepaper.experiments.pretrained import publish

    run = tmp_path / "td3-seed1"
    run.mkdir()
    marker = tmp_path / "marker"
    _crafted_zip(run / "policy.zip", marker)
    with pytest.raises(FileNotFoundError, match="convert-policy"):
        publish(run, tmp_path / "dst")
    assert not marker.exists() and not (tmp_path / "dst").exists()


def test_publish_skips_a_directory_that_is_not_a_run_name(tmp_path, capsys):
    from vinepaper.experiments.cli import main

    odd = tmp_path / "runs" / "smoke" / "ppo-seedX"
    odd.mkdir(parents=True)
    (odd / "policy.safetensors").write_bytes(b"")
    rc = main(["publish", "--profile", "smoke", "--runs-dir", str(tmp_path / "runs"), "--to", str(tmp_path / "p")])
    assert rc == 2 and "not a run directory name" in capsys.readouterr().err
    assert not (tmp_path / "p").exists()


@pytest.mark.parametrize("argv, says", [
    (["--threads", "1000000"], "TrainArgs.threads must be <="),
    (["--n-envs", "1000000000"], "TrainArgs.n_envs must be <= 4,096"),
    (["--seed", "99999999999"], "TrainArgs.seed must be <="),
    (["--algo", "sac", "--hyper", "buffer_size=10000000000000"], "sac buffer_size must be <="),
    (["--algo", "td3_ff", "--hyper", "buffer_size=10000000000000"], "td3_ff buffer_size must be <="),
])
def test_sizes_past_what_the_machine_holds_are_refused_in_one_line(tmp_path, capsys, argv, says):
    import time

    from vinepaper.experiments.cli import main

    t0 = time.perf_counter()
    rc = main(["train", "--profile", "smoke", "--map", "synthetic", "--runs-dir", str(tmp_path / "runs"),
               "--no-progress-bar", *argv])
    err = capsys.readouterr().err
    assert rc == 2 and says in err and len(err.strip().splitlines()) == 1, err
    assert time.perf_counter() - t0 < 20  # refused before anything is built (imports dominate on a busy machine)
    assert not (tmp_path / "runs").exists()


def test_an_entrapment_window_longer_than_any_episode_is_refused():
    from vinepaper.sim.mdp import MDPParams

    with pytest.raises(ValueError, match="entrapment_window must be <= 10,000"):
        MDPParams(entrapment_window=10**9)
    assert MDPParams(entrapment_window=10_000).entrapment_window == 10_000


def test_threads_from_the_environment_are_capped_not_refused(monkeypatch):
    from vinepaper import limits
    from vinepaper.experiments.training import set_threads

    monkeypatch.setenv("OMP_NUM_THREADS", str(limits.max_threads() + 7))
    assert set_threads(None) == limits.max_threads()
    with pytest.raises(ValueError, match="threads must be <="):
        set_threads(limits.max_threads() + 1)
    set_threads(1)


_FAKE_PIPELINE = r"""
import sys, time
from vinepaper.experiments import pipeline
# a stand-in for Snakemake: a process group with a job under it, both writing while they live
job = "import time, sys\nwhile True:\n    open(sys.argv[1], 'a').write('x'); time.sleep(0.05)"
snake = ("import subprocess, sys, time\n"
         f"subprocess.Popen([sys.executable, '-c', {job!r}, sys.argv[1] + '.job'])\n"
         "while True:\n    open(sys.argv[1], 'a').write('x'); time.sleep(0.05)")
pipeline.snakemake_command = lambda **kw: [sys.executable, "-c", snake, sys.argv[1]]
pipeline._clear_stale_lock = lambda *a: None
sys.exit(pipeline.run_pipeline(workdir=sys.argv[2]))
"""


@pytest.mark.slow
@pytest.mark.parametrize("sigint", ["default", "ignored"])
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP"])
def test_a_terminated_pipeline_leaves_no_process_behind(tmp_path, sig, sigint):
    """``sigint="ignored"``: started as a shell without job control starts a background job (SIGINT ignored,
    inherited by every child), the pipeline still stops Snakemake and its jobs."""
    import signal
    import subprocess
    import sys
    import time

    marker = tmp_path / "alive"
    sigint_as = signal.SIG_IGN if sigint == "ignored" else signal.SIG_DFL
    proc = subprocess.Popen([sys.executable, "-c", _FAKE_PIPELINE, str(marker), str(tmp_path / "work")],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, sigint_as))
    deadline = time.time() + 240  # a loaded machine starts Python slowly; the wait ends as soon as both are up
    while not (marker.exists() and (tmp_path / "alive.job").exists()) and time.time() < deadline:
        time.sleep(0.1)
    assert marker.exists(), proc.stdout.read() if proc.poll() is not None else "the stand-in never started"
    proc.send_signal(getattr(signal, sig))
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, out
    assert "stopping the pipeline (SIGINT" in out
    time.sleep(0.5)
    sizes = (marker.stat().st_size, (tmp_path / "alive.job").stat().st_size)
    time.sleep(0.5)
    assert (marker.stat().st_size, (tmp_path / "alive.job").stat().st_size) == sizes  # nothing writes any more
    assert not (tmp_path / "work" / ".snakemake" / "vinepaper-pipeline.pid").exists()


_STUBBORN_PIPELINE = _FAKE_PIPELINE.replace(
    'snake = ("import subprocess, sys, time\\n"',
    'snake = ("import signal, subprocess, sys, time\\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\\n"'
    '"signal.signal(signal.SIGTERM, signal.SIG_IGN)\\n"')


@pytest.mark.slow
def test_ctrl_c_in_quick_succession_escalates_and_never_escapes_as_a_traceback(tmp_path):
    """A Snakemake that takes its time to stop (it ignores SIGINT and SIGTERM here) and three Ctrl-C a few
    milliseconds apart, the later ones landing while the first is being forwarded: SIGINT, SIGTERM, then SIGKILL,
    rc 130, no traceback, nothing left running."""
    import signal
    import subprocess
    import sys
    import time

    assert _STUBBORN_PIPELINE != _FAKE_PIPELINE
    marker = tmp_path / "alive"
    # started as from a terminal, SIGINT at its default (a test worker may run with it ignored, and a runner that
    # inherits that ignores Ctrl-C as its shell asked: see the test above)
    proc = subprocess.Popen([sys.executable, "-c", _STUBBORN_PIPELINE, str(marker), str(tmp_path / "work")],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 240
    while not (marker.exists() and (tmp_path / "alive.job").exists()) and time.time() < deadline:
        time.sleep(0.1)
    assert marker.exists(), proc.stdout.read() if proc.poll() is not None else "the stand-in never started"
    for _ in range(3):
        proc.send_signal(signal.SIGINT)
        time.sleep(0.005)
    # the kernel merges a signal that comes while the same one is still pending: the three may arrive as two, so
    # Ctrl-C goes on, as a user's would, until the runner has escalated to SIGKILL and ended
    deadline = time.time() + 60
    while proc.poll() is None and time.time() < deadline:
        time.sleep(0.3)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "Traceback" not in out, out
    assert "SIGINT to Snakemake" in out and "SIGKILL to Snakemake" in out, out
    time.sleep(0.5)
    size = marker.stat().st_size
    time.sleep(0.5)
    assert marker.stat().st_size == size  # the stand-in is gone


def test_a_broken_profiles_file_leaves_version_and_help_working(tmp_path, monkeypatch, capsys):
    from vinepaper import paths, profiles
    from vinepaper.experiments.cli import main

    broken = tmp_path / "profiles.json"
    broken.write_text("{broken")
    monkeypatch.setattr(paths, "PROFILES", broken, raising=False)
    monkeypatch.setattr(profiles, "PROFILES_FILE", broken)
    monkeypatch.setattr(profiles.profile_names, "__defaults__", (broken,))
    monkeypatch.setattr(profiles.load_profile, "__defaults__", (broken,))
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and "vinepaper" in capsys.readouterr().out
    rc = main(["train", "--profile", "smoke", "--runs-dir", str(tmp_path / "runs")])
    err = capsys.readouterr().err
    assert rc == 2 and "cannot be read" in err and "git checkout -- data/profiles.json" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "runs").exists()


def test_deeply_nested_json_is_refused_not_a_recursion_error(tmp_path, capsys):
    import json
    import struct

    from vinepaper.agents.savefile import SaveFileError, read_meta
    from vinepaper.experiments.cli import main

    rc = main(["train", "--profile", "smoke", "--runs-dir", str(tmp_path / "runs"), "--hyper",
               "x=" + "[" * 100_000])
    assert rc == 2 and "nested too deeply" in capsys.readouterr().err
    deep = "[" * 100_000 + "]" * 100_000
    header = json.dumps({"__metadata__": {"vinepaper": deep}}).encode()
    (tmp_path / "deep.safetensors").write_bytes(struct.pack("<Q", len(header)) + header)
    with pytest.raises(SaveFileError):
        read_meta(tmp_path / "deep.safetensors")


# ------------------------------------------------------------------------------------ crafted policy files
@pytest.fixture(scope="module")
def ppo_file(tmp_path_factory):
    """A real committed PPO policy file, and its tree and meta to tamper with."""
    from tests.conftest import ROOT
    from vinepaper.agents import savefile

    path = ROOT / "pretrained" / "quick" / "ppo-seed0" / "policy.safetensors"
    tree, meta = savefile.load(path)
    return path, tree, meta


def _write(tmp_path, tree, meta, name="p.safetensors"):
    from vinepaper.agents import savefile

    return savefile.save(tmp_path / name, tree, meta)


def test_a_header_asking_for_huge_layers_is_refused_before_building(tmp_path, ppo_file):
    import time

    from vinepaper.agents import load_policy
    from vinepaper.agents.savefile import SaveFileError

    _, tree, meta = ppo_file
    meta = {**meta, "policy_kwargs": {**meta["policy_kwargs"], "net_arch": {"pi": [100_000, 100_000],
                                                                             "vf": [100_000]}}}
    path = _write(tmp_path, tree, meta)
    t0 = time.perf_counter()
    with pytest.raises(SaveFileError, match="layer width 100000 outside"):
        load_policy("ppo", path)
    assert time.perf_counter() - t0 < 10  # no network is built: a width of 100,000 would take minutes and gigabytes


@pytest.mark.parametrize("damage, says", [
    ("float64", "is torch.float64, not float32"),
    ("nan", "NaN or infinite"),
])
def test_weights_of_another_dtype_or_not_finite_are_refused(tmp_path, ppo_file, damage, says):
    import torch

    from vinepaper.agents import load_policy
    from vinepaper.agents.savefile import SaveFileError

    _, tree, meta = ppo_file
    sd = dict(tree["policy"])
    name = next(iter(sd))
    sd[name] = sd[name].double() if damage == "float64" else torch.full_like(sd[name], float("nan"))
    path = _write(tmp_path, {"policy": sd}, meta)
    with pytest.raises(SaveFileError, match=says):
        load_policy("ppo", path)


def test_tensors_the_tree_does_not_use_are_refused(tmp_path, ppo_file):
    import json

    import torch
    from safetensors.torch import load_file, save_file

    from vinepaper.agents import savefile

    src, _, _ = ppo_file
    header = savefile.read_meta(src)
    tensors = load_file(str(src))
    tensors["smuggled"] = torch.zeros(3)
    header["sha256"]["smuggled"] = savefile._digest(tensors["smuggled"])
    out = tmp_path / "extra.safetensors"
    save_file(tensors, str(out), metadata={"vinepaper": json.dumps(header)})
    with pytest.raises(savefile.SaveFileError, match="tensors its tree does not use"):
        savefile.load(out)


def test_a_huge_header_and_a_link_to_proc_are_refused(tmp_path):
    import os
    import struct

    from vinepaper.agents.savefile import SaveFileError, read_meta

    big = tmp_path / "big.safetensors"
    n = 60 * 2**20
    with open(big, "wb") as f:
        f.write(struct.pack("<Q", n))
        f.truncate(8 + n + 16)  # sparse: 60 MB of header on disk costs nothing
    with pytest.raises(SaveFileError, match="header length"):
        read_meta(big)
    link = tmp_path / "mem.safetensors"
    os.symlink("/proc/self/mem", link)
    with pytest.raises(SaveFileError, match="not a regular file"):
        read_meta(link)


def test_a_file_asking_for_gigabytes_of_tensors_is_refused_unread(tmp_path):
    import json
    import struct

    from vinepaper.agents.savefile import FORMAT, VERSION, SaveFileError, load

    meta = json.dumps({"format": FORMAT, "version": VERSION, "meta": {}, "tree": {"__tensor__": "w"},
                       "sha256": {"w": "0" * 64}})
    n_bytes = 3 * 2**30
    st = {"__metadata__": {"vinepaper": meta}, "w": {"dtype": "F32", "shape": [n_bytes // 4],
                                                     "data_offsets": [0, n_bytes]}}
    head = json.dumps(st).encode()
    path = tmp_path / "sparse.safetensors"
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(head)) + head)
        f.truncate(8 + len(head) + n_bytes)  # sparse
    with pytest.raises(SaveFileError, match="asks for 3.0 GiB"):
        load(path)


def test_a_cuda_device_without_cuda_is_refused(tmp_path, capsys):
    import torch

    from vinepaper.experiments.cli import main

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    rc = main(["train", "--profile", "smoke", "--device", "cuda:99", "--runs-dir", str(tmp_path / "r")])
    assert rc == 2 and "no CUDA device" in capsys.readouterr().err and not (tmp_path / "r").exists()


# --------------------------------------------------------------------------------------- damaged checkpoints
@pytest.fixture(scope="module")
def interrupted_sac(tmp_path_factory):
    """A recurrent SAC smoke run stopped right after its first checkpoint (as a kill would leave it)."""
    from vinepaper.experiments import training
    from vinepaper.experiments.training import TrainArgs, train

    root = tmp_path_factory.mktemp("runs")

    class Stop(Exception):
        pass

    def stop(run, state):
        raise Stop

    mp = pytest.MonkeyPatch()
    mp.setattr(training, "_after_checkpoint", stop)
    args = TrainArgs(algo="sac", seed=0, profile="smoke", map_source="synthetic", runs_dir=str(root),
                     progress_bar=False, total_timesteps=1600)
    with pytest.raises(Stop):
        train(args)
    mp.undo()
    return root, args


def _snapshot(run):
    return {str(p.relative_to(run)): p.read_bytes() for p in sorted(run.rglob("*")) if p.is_file()}


def _damage_state(key, value):
    def damage(run, ck):
        import json

        st = json.loads((run / "checkpoints" / "state.json").read_text())
        st[key] = value
        (run / "checkpoints" / "state.json").write_text(json.dumps(st))
    return damage


def _damage_buffer(key, value):
    def damage(run, ck):
        import numpy as np

        f = ck / "replay_buffer.npz"
        with np.load(f) as z:
            arrays = {k: z[k] for k in z.files}
        arrays[key] = value(arrays[key])
        np.savez(f, **arrays)
    return damage


@pytest.mark.parametrize("damage, says", [
    (_damage_state("best_success", "high"), "best_success"),
    (_damage_state("checkpoint", "../../elsewhere"), "must name a checkpoint of this run"),
    (_damage_state("timesteps", -5), "must be a count >= 0"),
    (_damage_buffer("pos", lambda a: a * 0 - 3), "write position"),
    (_damage_buffer("pos", lambda a: a * 0 + 10**9), "write position"),
    (_damage_buffer("final_slot", lambda a: a + 10**6), "final_slot holds values outside"),
    (_damage_buffer("kin", lambda a: a[:, :1]), "buffer of shape"),
    (_damage_buffer("full", lambda a: __import__("numpy").array([True, False])), "write position"),
], ids=["best-type", "path-outside", "negative-steps", "neg-pos", "huge-pos", "slot-range", "shape", "vector-flag"])
@pytest.mark.slow
def test_a_refused_resume_changes_no_byte_of_the_run(interrupted_sac, tmp_path, damage, says):
    import dataclasses
    import json
    import shutil

    from vinepaper.experiments.training import train

    src_root, args = interrupted_sac
    root = tmp_path / "runs"
    shutil.copytree(src_root, root)
    run = root / "smoke" / "sac-seed0"
    name = json.loads((run / "checkpoints" / "state.json").read_text())["checkpoint"]
    damage(run, run / "checkpoints" / name)
    before = _snapshot(run)
    with pytest.raises((RuntimeError, ValueError), match=says):
        train(dataclasses.replace(args, runs_dir=str(root)))
    assert _snapshot(run) == before


@pytest.mark.slow  # its fixture trains a smoke run to its first checkpoint
def test_the_command_line_says_a_refused_resume_in_one_line(interrupted_sac, tmp_path, capsys):
    import shutil

    from vinepaper.experiments.cli import main

    src_root, _ = interrupted_sac
    root = tmp_path / "runs"
    shutil.copytree(src_root, root)
    run = root / "smoke" / "sac-seed0"
    _damage_state("best_success", "high")(run, None)
    before = _snapshot(run)
    rc = main(["train", "--algo", "sac", "--profile", "smoke", "--map", "synthetic", "--runs-dir", str(root),
               "--total-timesteps", "1600", "--no-progress-bar"])
    err = capsys.readouterr().err
    assert rc == 2 and "best_success" in err and len(err.strip().splitlines()) == 1, err
    assert _snapshot(run) == before


def test_training_on_the_aerial_map_without_it_says_where_to_put_it_and_creates_nothing(tmp_path, monkeypatch,
                                                                                       capsys):
    from vinepaper.experiments.cli import main

    monkeypatch.setenv("VINEPAPER_AERIAL_MAP", str(tmp_path / "no-such-map.jpg"))
    rc = main(["train", "--algo", "ppo", "--profile", "smoke", "--map", "aerial", "--runs-dir", str(tmp_path / "r"),
               "--no-progress-bar"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "no-such-map.jpg" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("argv", [
    ["train", "--algo", "ppo", "--seed", "0", "--profile", "smoke", "--map", "aerial", "--no-progress-bar"],
    ["benchmark", "--algo", "ppo", "--seed", "0", "--profile", "quick", "--map", "aerial"],
    ["controllers", "--name", "mppi"],
    ["verify", "--profile", "quick", "--runs", "ppo-seed0", "--no-benchmark"],
    ["results", "--map", "aerial", "--no-download", "--", "-n"],
], ids=lambda a: a[0])
def test_a_missing_aerial_map_is_one_line_with_the_fix_on_every_command(argv, tmp_path, monkeypatch, capsys):
    from vinepaper.experiments.cli import main

    monkeypatch.setenv("VINEPAPER_AERIAL_MAP", str(tmp_path / "missing.jpg"))
    if argv[0] in ("train", "benchmark"):
        argv = [*argv, "--runs-dir", str(tmp_path / "runs")]
    if argv[0] == "benchmark":  # a run to drive: the committed policy
        import shutil

        from vinepaper import paths
        run = tmp_path / "runs" / "quick" / "ppo-seed0"
        run.mkdir(parents=True)
        shutil.copy(paths.PRETRAINED / "quick" / "ppo-seed0" / paths.POLICY_FILE, run / paths.POLICY_FILE)
    rc = main(argv)
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith(f"vinepaper {argv[0]}: ") and "missing.jpg" in err[0], err
    assert "VINEPAPER_AERIAL_MAP" in err[0] and "Traceback" not in err[0], err


def test_an_unknown_controller_name_is_one_line_that_suggests_the_closest_and_drives_nothing(capsys):
    from vinepaper.experiments.cli import main

    rc = main(["controllers", "--name", "mpi"])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 2 and len(err) == 1, err
    assert "'mpi'" in err[0] and "Did you mean 'mppi'?" in err[0] and "Traceback" not in err[0], err


def test_publishing_again_never_overwrites_a_published_run_unless_forced(tmp_path, capsys):
    """A run already published (the same policy) is skipped: its committed results may have been re-derived or
    re-stamped since; --force copies its files over."""
    import shutil

    from vinepaper import paths
    from vinepaper.experiments.cli import main

    run = tmp_path / "runs" / "quick" / "ppo-seed0"
    run.mkdir(parents=True)
    for f in (paths.POLICY_FILE, "evaluation.json"):
        shutil.copy(paths.PRETRAINED / "quick" / "ppo-seed0" / f, run / f)
    argv = ["publish", "--profile", "quick", "--runs-dir", str(tmp_path / "runs"), "--to", str(tmp_path / "p")]
    assert main(argv) == 0
    published = tmp_path / "p" / "quick" / "ppo-seed0" / "evaluation.json"
    published.write_text(published.read_text().replace("{", "{ ", 1))  # as if re-stamped since
    newer = published.read_bytes()
    capsys.readouterr()
    assert main(argv) == 0 and published.read_bytes() == newer
    assert "already published" in capsys.readouterr().out
    assert main([*argv, "--force"]) == 0 and published.read_bytes() == (run / "evaluation.json").read_bytes()
