"""A real browser for the tests: headless Chromium (Debian's ``chromium`` package) driven by Playwright (PyPI),
pointed at the installed browser with ``executable_path`` (Playwright's own browser download cannot work
offline). ``.ci/run`` installs ``chromium`` with apt-get when it is missing, so CI always runs these tests;
elsewhere they skip, saying why."""

from __future__ import annotations

import contextlib
import http.server
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest

#: the flags this machine's closed network needs (no background connections, no QUIC, no first-run work)
CHROMIUM_ARGS = ["--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]


def chromium_path() -> str:
    """The Chromium to drive ($CHROMIUM, else ``chromium`` on the PATH), or skip the test naming the fix."""
    try:
        import playwright  # noqa: F401
    except ImportError:
        pytest.skip("playwright is not installed (it is in environment.lock: python3 run.py test installs it)")
    exe = os.environ.get("CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    if not exe:
        pytest.skip("no Chromium found: install Debian's `chromium` (apt-get install chromium; .ci/run does) "
                    "or set CHROMIUM=/path/to/chrome")
    return exe


@contextlib.contextmanager
def browser_page():
    """``(page, problems)``: a fresh page, and the list its console errors and uncaught exceptions go to."""
    from playwright.sync_api import sync_playwright

    exe = chromium_path()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page()
            problems: list[str] = []
            page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
            page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
            yield page, problems
        finally:
            browser.close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def serve(directory: Path):
    """A static HTTP server for ``directory`` on 127.0.0.1; yields its base URL."""

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def __init__(self, *a, **kw):
            super().__init__(*a, directory=str(directory), **kw)

        def log_message(self, *a):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


@contextlib.contextmanager
def jupyter_lab(root: Path, env: dict, timeout: float = 120):
    """``jupyter lab --no-browser`` on 127.0.0.1 serving ``root``; yields ``(base_url, token)``."""
    port, token = free_port(), "vinepaper-test"
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
           f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root}", "--LabApp.expose_app_in_browser=True"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:  # CI containers run as root
        cmd.append("--allow-root")
    state = root / ".jupyter-test"  # no user settings, no restored workspace: the lab a new user sees
    env = {**env, "JUPYTER_CONFIG_DIR": str(state / "config"), "JUPYTER_RUNTIME_DIR": str(state / "runtime"),
           "JUPYTERLAB_WORKSPACES_DIR": str(state / "workspaces"), "JUPYTERLAB_SETTINGS_DIR": str(state / "settings")}
    log = open(root / "jupyter-lab.log", "w")
    proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    try:
        t0 = time.monotonic()
        while True:
            try:
                urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=2)
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() - t0 > timeout:
                    log_text = (root / "jupyter-lab.log").read_text()[-3000:]
                    raise RuntimeError("jupyter lab did not start:\n" + log_text) from None
                time.sleep(0.5)
        yield base, token
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


def broken_images(page) -> list[str]:
    """The ``src`` of every ``<img>`` on the page that did not render (``naturalWidth == 0``), after scrolling
    through it so lazy images load."""
    page.evaluate("""async () => {
        for (const img of document.images) { img.loading = 'eager'; }
        await Promise.all([...document.images].map(i => i.complete ? null :
            new Promise(r => { i.onload = r; i.onerror = r; })));
    }""")
    return page.evaluate("[...document.images].filter(i => !(i.naturalWidth > 0)).map(i => i.src.slice(0, 80))")
