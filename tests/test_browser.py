"""JupyterLab in a real browser: a new user's clean clone, ``jupyter lab --no-browser`` on 127.0.0.1, headless
Chromium (see tests/browser.py). Notebook 01 runs and shows its figures; a training's progress bar renders as a
widget (ipywidgets is in the lock), not as an 'install ipywidgets' note."""

import time

import jupytext
import pytest

pytestmark = pytest.mark.slow


def _open_and_run_all(page, base, token, path, timeout=180_000):
    page.goto(f"{base}/lab/tree/{path}?token={token}")
    page.wait_for_function("path => { const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;"
                           " const k = w && w.context && w.context.path === path && w.sessionContext"
                           " && w.sessionContext.session && w.sessionContext.session.kernel;"
                           " return k && k.status === 'idle'; }", arg=path, timeout=timeout)
    page.evaluate("window.jupyterapp.commands.execute('notebook:run-all-cells')")


def _idle(page, timeout=300):
    """Wait until every cell of the current notebook has run (no '[*]' prompt) and the kernel is idle."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        busy = page.evaluate("() => { const w = window.jupyterapp.shell.currentWidget;"
                             " return w.sessionContext.session.kernel.status !== 'idle' ||"
                             " [...document.querySelectorAll('.jp-InputPrompt')]"
                             ".some(p => p.textContent.includes('*')) }")
        if not busy:
            return
        time.sleep(0.5)
    raise TimeoutError("the notebook did not finish running")


def test_jupyterlab_runs_a_notebook_and_shows_figures_and_a_progress_bar(tmp_path):
    from browser import browser_page, jupyter_lab
    from conftest import clone_env, make_clean_clone

    clone = make_clean_clone(tmp_path / "clone")
    bar = jupytext.reads(
        "# %%\nfrom vinepaper.experiments.training import TrainArgs, train\n"
        "run = train(TrainArgs(algo='ppo', profile='smoke', map_source='synthetic', total_timesteps=4096))\n"
        "print('trained', run.name)\n", fmt="py:percent")
    bar.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"}
    jupytext.write(bar, clone / "progress.ipynb")
    with jupyter_lab(clone, clone_env(clone)) as (base, token), browser_page() as (page, _):
        page.set_viewport_size({"width": 1280, "height": 900})
        _open_and_run_all(page, base, token, "notebooks/01_robot_model.ipynb")
        page.wait_for_selector(".jp-OutputArea-output img", timeout=180_000)
        _idle(page)
        widths = page.evaluate("[...document.querySelectorAll('.jp-OutputArea-output img')].map(i => i.naturalWidth)")
        assert len(widths) >= 6 and all(w > 0 for w in widths), widths
        assert not page.query_selector(".jp-OutputArea-output[data-mime-type='application/vnd.jupyter.stderr'] "
                                       ":text('Traceback')")

        _open_and_run_all(page, base, token, "progress.ipynb")
        # tqdm.auto in JupyterLab: an ipywidgets progress bar, not the 'install ipywidgets' note
        page.wait_for_selector(".jp-OutputArea-output .widget-hprogress", timeout=180_000)
        _idle(page)
        text = page.evaluate("window.jupyterapp.shell.currentWidget.node.innerText")
        assert "trained ppo-seed0" in text and "ipywidgets" not in text
        assert "4.10k/4.10k" in text or "4096/4096" in text, text[-500:]  # the finished bar reads the run's total
        page.screenshot(path=str(tmp_path / "progress.png"))
