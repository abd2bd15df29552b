"""The map loader, segment cutting, the aerial-map fetch, synthetic vineyards, local window and hitbox."""

import hashlib
import http.server
import socket
import threading
import time

import numpy as np
import pytest
from PIL import Image

from vinepaper.sim import terrain
from vinepaper.sim.terrain import AerialMapUnavailable, MapError


# ---------------------------------------------------------------------------------------------- loading
def test_aerial_map_loads(aerial_path):
    m = terrain.load_passability(aerial_path)
    assert m.shape == (882, 1600)
    assert m.grid.dtype == np.float32 and not m.grid.flags.writeable
    assert 0.0 <= m.grid.min() and m.grid.max() == 1.0
    # MATLAB grayscale weights, rounded to 8 bits, of the decoded RGB
    rgb = np.asarray(Image.open(aerial_path).convert("RGB"), dtype=np.float64)
    for r, c in [(0, 0), (400, 800), (700, 550), (881, 1599), (123, 456)]:
        gray = np.floor(0.2989 * rgb[r, c, 0] + 0.5870 * rgb[r, c, 1] + 0.1140 * rgb[r, c, 2] + 0.5)
        assert m.grid[r, c] == np.float32(gray / 255)


def test_rgb_png_uses_matlab_weights(tmp_path):
    rgb = np.zeros((3, 4, 3), np.uint8)
    rgb[0, 0] = (255, 0, 0)
    rgb[1, 1] = (0, 255, 0)
    rgb[2, 2] = (0, 0, 255)
    rgb[2, 3] = (255, 255, 255)
    Image.fromarray(rgb).save(tmp_path / "m.png")
    g = terrain.load_passability(tmp_path / "m.png").grid
    assert g[0, 0] == np.float32(76 / 255)  # round(0.2989 * 255) = 76
    assert g[1, 1] == np.float32(150 / 255)  # round(0.5870 * 255) = 150
    assert g[2, 2] == np.float32(29 / 255)  # round(0.1140 * 255) = 29
    assert g[2, 3] == 1.0 and g[0, 1] == 0.0


def test_grayscale_png_and_npy(tmp_path):
    gray = np.array([[0, 128], [255, 64]], np.uint8)
    Image.fromarray(gray, mode="L").save(tmp_path / "g.png")
    np.testing.assert_array_equal(terrain.load_passability(tmp_path / "g.png").grid, gray / np.float32(255))
    np.save(tmp_path / "f.npy", np.array([[0.0, 0.5], [1.0, 0.25]]))
    np.testing.assert_array_equal(terrain.load_passability(tmp_path / "f.npy").grid, [[0, 0.5], [1, 0.25]])
    np.save(tmp_path / "u.npy", gray)
    assert terrain.load_passability(tmp_path / "u.npy").grid[1, 0] == 1.0


@pytest.mark.parametrize(
    ("name", "content", "match"),
    [
        ("empty.png", b"", "empty"),
        ("junk.png", b"this is not an image at all" * 10, "not an image"),
        ("junk.npy", b"\x93NUMPY garbage", "not a readable .npy"),
    ],
)
def test_bad_files_give_clear_errors(tmp_path, name, content, match):
    (tmp_path / name).write_bytes(content)
    with pytest.raises(MapError, match=match):
        terrain.load_passability(tmp_path / name)


def test_truncated_jpeg(tmp_path, aerial_path):
    data = aerial_path.read_bytes()
    (tmp_path / "cut.jpg").write_bytes(data[: len(data) // 3])
    with pytest.raises(MapError, match="corrupt or truncated"):
        terrain.load_passability(tmp_path / "cut.jpg")


@pytest.mark.parametrize(
    ("array", "match"),
    [
        (np.array([[0.1, np.nan]]), "non-finite"),
        (np.array([[0.1, 1.5]]), r"\[0, 1\]"),
        (np.array([[-0.2, 0.5]]), r"\[0, 1\]"),
        (np.zeros((2, 2, 2)), "2-D"),
        (np.zeros((0, 3)), "non-empty"),
    ],
)
def test_invalid_grids(tmp_path, array, match):
    np.save(tmp_path / "bad.npy", array)
    with pytest.raises(MapError, match=match):
        terrain.load_passability(tmp_path / "bad.npy")


def test_missing_file_names_the_fix(tmp_path):
    with pytest.raises(FileNotFoundError, match="VINEPAPER_AERIAL_MAP"):
        terrain.load_passability(tmp_path / "nope.jpg")


# --------------------------------------------------------------------------------------------- segments
def test_rectangular_segment_is_a_plain_crop():
    grid = np.random.default_rng(0).uniform(0, 0.9, (50, 60)).astype(np.float32)
    seg, off = terrain.cut_segment(grid, [[11, 21], [11, 40], [30, 40], [30, 21]])
    assert off == (10, 20) and seg.shape == (20, 20)
    np.testing.assert_array_equal(seg, grid[10:30, 20:40])


def test_polygon_segment_sets_outside_to_one():
    grid = np.zeros((30, 30), np.float32)
    # a diamond: corners at the middle of each side of the 1-based box [1..21] x [1..21]
    seg, off = terrain.cut_segment(grid, [[1, 11], [11, 21], [21, 11], [11, 1]])
    assert off == (0, 0) and seg.shape == (21, 21)
    assert seg[10, 10] == 0.0  # centre inside
    assert seg[0, 10] == 0.0  # a vertex is inside (on the boundary)
    assert seg[0, 0] == 1.0 and seg[20, 20] == 1.0  # corners of the box are outside
    assert seg[5, 5] == 0.0  # on the edge from (0, 10) to (10, 0)
    assert seg[4, 5] == 1.0  # just outside that edge
    # the diamond holds 2 * 10 * 11 + 1 = 221 cells
    assert int((seg == 0).sum()) == 221


def test_segment_errors_and_offsets(aerial):
    with pytest.raises(MapError, match="outside"):
        terrain.cut_segment(aerial.grid, [[0, 1], [0, 10], [10, 10], [10, 1]])
    with pytest.raises(MapError, match="four integer"):
        terrain.cut_segment(aerial.grid, [[1, 1], [1, 10], [10, 10]])
    seg = aerial.segment([[280, 400], [280, 520], [400, 520], [400, 400]], name="A")
    assert seg.shape == (121, 121) and seg.offset == (279, 399)
    np.testing.assert_array_equal(seg.grid, aerial.grid[279:400, 399:520])


# ----------------------------------------------------------------------------------------- window/hitbox
def test_local_window_indexing():
    grid = (np.arange(40 * 50).reshape(40, 50) / 4000).astype(np.float32)
    rng = np.random.default_rng(1)
    for _ in range(50):
        r, c = rng.integers(-15, 55, 2)
        x, y = r * 0.1 + rng.uniform(-0.049, 0.049), c * 0.1 + rng.uniform(-0.049, 0.049)
        w = terrain.local_window(grid, x, y)
        assert w.shape == (20, 20)
        for i in range(20):
            for j in range(20):
                rr, cc = r + i - 10, c + j - 10
                expect = grid[rr, cc] if 0 <= rr < 40 and 0 <= cc < 50 else 1.0
                assert w[i, j] == expect


def test_local_window_far_off_map_and_batched():
    grid = np.zeros((30, 30), np.float32)
    w = terrain.local_window(grid, np.array([-100.0, 500.0, 1.5]), np.array([1.0, 1.0, -50.0]))
    assert w.shape == (3, 20, 20) and (w == 1.0).all()
    xs = np.linspace(0, 2.9, 12).reshape(3, 4)
    assert terrain.local_window(grid, xs, 1.0).shape == (3, 4, 20, 20)


def test_hitbox_is_centred():
    grid = np.zeros((40, 40), np.float32)
    grid[18:23, 8:13] = 0.5  # the 5 x 5 block around cell (20, 10)
    hb = terrain.hitbox(grid, 2.0, 1.0)
    assert hb.shape == (5, 5) and (hb == 0.5).all()
    # one cell off centre sees a column of zeros
    assert (terrain.hitbox(grid, 2.0, 1.1) == 0.5).sum() == 20


# -------------------------------------------------------------------------------------------- synthetic
def test_synthetic_is_seeded_and_valid():
    a = terrain.synthetic_vineyard((80, 100), seed=3)
    b = terrain.synthetic_vineyard((80, 100), seed=3)
    c = terrain.synthetic_vineyard((80, 100), seed=4)
    np.testing.assert_array_equal(a.grid, b.grid)
    assert not np.array_equal(a.grid, c.grid)
    assert a.shape == (80, 100) and a.grid.min() >= 0 and a.grid.max() == 1.0
    assert 0.05 < (a.grid == 1.0).mean() < 0.6


def test_synthetic_rows_have_the_chosen_spacing():
    m = terrain.synthetic_vineyard((200, 200), seed=0, row_spacing=2.5, n_trees=0, gap_fraction=0.0)
    profile = m.grid[:, 40:160].mean(axis=1) - m.grid[:, 40:160].mean()  # across the rows (angle 0)
    spectrum = np.abs(np.fft.rfft(profile))
    period_cells = len(profile) / (1 + np.argmax(spectrum[1:]))
    assert period_cells == pytest.approx(25, rel=0.1)
    # rotated by 90 degrees, the rows run the other way
    r = terrain.synthetic_vineyard((200, 200), seed=0, row_spacing=2.5, n_trees=0, gap_fraction=0.0, angle_deg=90)
    assert r.grid[:, 40:160].mean(axis=1).std() < r.grid[40:160, :].mean(axis=0).std()


# ------------------------------------------------------------------------------------------------ fetch
class _Server:
    def __init__(self, directory):
        handler = lambda *a, **k: http.server.SimpleHTTPRequestHandler(*a, directory=str(directory), **k)  # noqa: E731
        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        self.port = self.httpd.server_address[1]
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def no_env(monkeypatch):
    monkeypatch.delenv("VINEPAPER_AERIAL_MAP", raising=False)


def test_fetch_downloads_and_checks_hash(tmp_path, no_env):
    served = tmp_path / "srv"
    served.mkdir()
    payload = np.random.default_rng(0).bytes(5000)
    (served / "image.jpg").write_bytes(payload)
    digest = hashlib.sha256(payload).hexdigest()
    cache = tmp_path / "data" / "map.jpg"
    with _Server(served) as srv:
        url = f"http://127.0.0.1:{srv.port}/image.jpg"
        got = terrain.fetch_aerial_map(url=url, sha256=digest, cache=cache)
        assert got == cache and cache.read_bytes() == payload
        # a second call uses the verified cache (works with the server gone too)
    assert terrain.fetch_aerial_map(url="http://127.0.0.1:9/none", sha256=digest, cache=cache) == cache
    cache.write_bytes(b"tampered")
    with pytest.raises(MapError, match="sha256"):
        terrain.fetch_aerial_map(url="http://127.0.0.1:9/none", sha256=digest, cache=cache)


def test_fetch_rejects_a_wrong_download(tmp_path, no_env):
    served = tmp_path / "srv"
    served.mkdir()
    (served / "image.jpg").write_bytes(b"not the map")
    with _Server(served) as srv, pytest.raises(MapError, match="sha256"):
        terrain.fetch_aerial_map(url=f"http://127.0.0.1:{srv.port}/image.jpg", sha256="0" * 64,
                                 cache=tmp_path / "m.jpg")
    assert not (tmp_path / "m.jpg").exists()


def test_fetch_offline_fails_fast_with_instructions(tmp_path, no_env):
    with socket.socket() as s:  # a loopback port with nobody listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.perf_counter()
    with pytest.raises(AerialMapUnavailable, match="VINEPAPER_AERIAL_MAP") as err:
        terrain.fetch_aerial_map(url=f"http://127.0.0.1:{port}/image.jpg", cache=tmp_path / "m.jpg")
    assert time.perf_counter() - t0 < 5
    assert str(tmp_path / "m.jpg") in str(err.value)
    # one error for the user: the network stack's chain is not printed, its error is kept as .cause for debugging
    import traceback

    shown = "".join(traceback.format_exception(err.value))
    assert "During handling" not in shown and "direct cause" not in shown and "urllib3" not in shown
    assert shown.count("Traceback (most recent call last)") == 1
    assert err.value.__cause__ is None and err.value.__suppress_context__
    assert "ConnectionError" in type(err.value.cause).__name__


def test_fetch_uses_env_var(tmp_path, monkeypatch, aerial_path):
    monkeypatch.setenv("VINEPAPER_AERIAL_MAP", str(aerial_path))
    assert terrain.fetch_aerial_map(url="http://127.0.0.1:9/none", cache=tmp_path / "m.jpg") == aerial_path
    monkeypatch.setenv("VINEPAPER_AERIAL_MAP", str(tmp_path / "missing.jpg"))
    with pytest.raises(AerialMapUnavailable, match="does not exist"):
        terrain.fetch_aerial_map(url="http://127.0.0.1:9/none", cache=tmp_path / "m.jpg")


def test_fetch_names_an_unsupported_url_instead_of_a_hash_mismatch(tmp_path, no_env):
    with pytest.raises(AerialMapUnavailable, match="could not download.*ftp2://") as err:
        terrain.fetch_aerial_map(url="ftp2://example.org/map.jpg", cache=tmp_path / "m.jpg")
    assert "sha256 check" not in str(err.value)


def test_transparent_maps_are_refused_and_opaque_alpha_is_fine(tmp_path):
    from PIL import Image

    rgba = np.zeros((20, 30, 4), np.uint8)
    rgba[..., 3] = 255
    Image.fromarray(rgba, "RGBA").save(tmp_path / "opaque.png")
    assert terrain.load_passability(tmp_path / "opaque.png").grid.max() == 0.0
    rgba[:5, :5, 3] = 0  # transparent black
    Image.fromarray(rgba, "RGBA").save(tmp_path / "holes.png")
    with pytest.raises(MapError, match="25 pixels are transparent"):
        terrain.load_passability(tmp_path / "holes.png")
    la = np.zeros((20, 30, 2), np.uint8)
    la[..., 1] = 255
    la[0, 0, 1] = 10
    Image.fromarray(la, "LA").save(tmp_path / "la.png")
    with pytest.raises(MapError, match="1 pixels are transparent"):
        terrain.load_passability(tmp_path / "la.png")


def test_decompression_bomb_and_16_bit_images(tmp_path, monkeypatch):
    from PIL import Image

    Image.fromarray(np.zeros((40, 60), np.uint8)).save(tmp_path / "big.png")
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 500)  # 2400 pixels > 2 x the limit: PIL calls it a bomb
    with pytest.raises(MapError, match="MAX_IMAGE_PIXELS"):
        terrain.load_passability(tmp_path / "big.png")
    monkeypatch.undo()
    sixteen = (np.linspace(0, 65535, 40 * 60).reshape(40, 60)).astype(np.uint16)
    Image.fromarray(sixteen).save(tmp_path / "g16.png")  # PIL reopens this as mode I (32-bit)
    grid = terrain.load_passability(tmp_path / "g16.png").grid
    assert grid.min() == 0.0 and abs(grid.max() - 1.0) < 1e-6
    Image.fromarray((np.arange(40 * 60).reshape(40, 60) * 1000).astype(np.int32), "I").save(tmp_path / "i32.tif")
    with pytest.raises(MapError, match="32-bit integer image"):
        terrain.load_passability(tmp_path / "i32.tif")
