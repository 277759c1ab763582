"""maps fetch against a local tile server on 127.0.0.1 serving the real Vegas tile.

The server places the SpaceNet Vegas image (logo strip cut off) in the Web Mercator
world at zoom 19 (its own ~0.24 m/px) and serves it as XYZ tiles, as Static Maps
patches, and as every kind of failure the fetcher must survive.
"""
import http.server
import importlib.machinery
import importlib.util
import os
import re
import subprocess
import threading
import time
import urllib.parse

import cv2
import numpy as np
import pytest
import yaml

from satloc.fetch import client as fclient
from satloc.fetch import mercator
from satloc.mapbundle import load_bundle, open_raster, raster_to_rgb

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.environ.get("SATLOC_SHARED_DATA", os.path.join(REPO, "..", "shared", "data"))
TIF = os.path.join(SHARED, "spacenet_vegas_img0", "RGB-PanSharpen_AOI_2_Vegas_img0.tif")
MAPS = os.path.join(REPO, "scripts", "maps")
ZOOM = 19
KEY = "SeCrEt-KeY-0123456789"
LOGO_ROW = 1160


def _load_maps():
    loader = importlib.machinery.SourceFileLoader("maps_cli", MAPS)
    spec = importlib.util.spec_from_loader("maps_cli", loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


MAPS_CLI = _load_maps()


class World:
    """The image in world pixels: its top-left corner at world pixel (x0, y0) (edges)."""

    def __init__(self, rgb):
        self.rgb = rgb
        grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        self.road = np.where(grey < 50, 0, 255).astype(np.uint8)
        lat, lon = 36.2388, -115.1688
        cx, cy = mercator.latlon_to_world(lat, lon, ZOOM)
        # Not tile-aligned on purpose.
        self.x0 = float(np.floor(cx - rgb.shape[1] / 2)) + 0.0
        self.y0 = float(np.floor(cy - rgb.shape[0] / 2)) + 0.0

    def crop(self, layer, left, top, w, h, f=1):
        """Zoom-19 world pixels [left, left + f w) x [top, top + f h) as w x h pixels.

        Sub-pixel (bilinear), reflected outside the image; f > 1 (a coarser zoom)
        area-averages f x f blocks.
        """
        src = self.rgb if layer == "sat" else self.road
        M = np.array([[1.0, 0.0, left - self.x0], [0.0, 1.0, top - self.y0]])
        out = cv2.warpAffine(src, M, (int(w * f), int(h * f)), borderMode=cv2.BORDER_REFLECT101,
                             flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
        return out if f == 1 else cv2.resize(out, (w, h), interpolation=cv2.INTER_AREA)

    def latlon(self, u, v):
        """lat/lon of image position (u, v) (pixel centres at integers)."""
        return mercator.world_to_latlon(self.x0 + u + 0.5, self.y0 + v + 0.5, ZOOM)


def png(image):
    ok, buf = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3
                           else image)
    assert ok
    return buf.tobytes()


class Handler(http.server.BaseHTTPRequestHandler):
    def log_message(self, *args):
        pass

    def send(self, code, body, ctype="image/png", length=None):
        self.send_response(code)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body) if length is None else length))
        self.end_headers()
        try:
            self.wfile.write(body)
        except (BrokenPipeError, ConnectionResetError):
            pass

    def do_GET(self):
        srv = self.server
        with srv.lock:
            srv.counts[self.path] = srv.counts.get(self.path, 0) + 1
            n = srv.counts[self.path]
            srv.seen_urls.append(self.path)
        url = urllib.parse.urlsplit(self.path)
        if url.path == "/staticmap":
            return self.static_map(urllib.parse.parse_qs(url.query))
        parts = url.path.strip("/").split("/")
        if len(parts) != 4:
            return self.send(404, b"no such path", "text/plain")
        mode, z, x, y = parts[0], int(parts[1]), int(parts[2]), int(parts[3].split(".")[0])
        if (x, y) in srv.fail_tiles or mode == "always500":
            return self.send(500, b"internal error", "text/plain")
        if mode == "flaky500" and n == 1:
            return self.send(503, b"try later", "text/plain")
        if mode == "slow" and n == 1 and (x + y) % 4 == 0:    # a few slow tiles suffice
            time.sleep(1.5)
        if mode == "html":
            return self.send(200, b"<html><body>Quota exceeded</body></html>", "text/html")
        if mode == "htmlpng":
            return self.send(200, b"<html><body>Quota exceeded</body></html>")
        if mode == "e404" or (mode == "hole" and (x, y) == srv.hole):
            return self.send(404, b"tile not found", "text/plain")
        if mode == "bomb":
            return self.send(200, srv.bomb)
        if mode == "big":
            return self.send(200, png(srv.world.crop("sat", x * 256, y * 256, 512, 512)))
        if mode == "redirect":
            self.send_response(302)
            self.send_header("Location", "http://tiles.invalid/%d/%d/%d.png" % (z, x, y))
            self.send_header("Content-Length", "0")
            self.end_headers()
            return None
        if mode == "e403":
            return self.send(403, b"forbidden", "text/plain")
        layer = "road" if mode == "road" else "sat"
        f = 2 ** (ZOOM - z)                   # zoom 19 pixels per pixel of this zoom
        body = png(srv.world.crop(layer, x * 256 * f, y * 256 * f, 256, 256, f))
        if mode == "trunc" or (mode == "truncfirst" and n == 1):
            body = body[:len(body) // 2]
        if mode == "short":                   # the connection drops mid-body
            return self.send(200, body[:len(body) // 2], length=len(body))
        return self.send(200, body)

    def static_map(self, q):
        if q.get("key", [""])[0] != KEY:
            return self.send(403, b"The provided API key is invalid.", "text/plain")
        if self.server.google_fail:
            return self.send(500, b"backend error", "text/plain")
        lat, lon = (float(v) for v in q["center"][0].split(","))
        zoom = int(q["zoom"][0])
        scale = int(q.get("scale", ["1"])[0])
        assert zoom == ZOOM and scale == 1 and q["size"][0] == "640x640"
        cx, cy = mercator.latlon_to_world(lat, lon, zoom)
        if self.server.google_jitter:
            # The server misplaces its patches by offsets of zero mean (in the order first
            # asked; a road patch shares its satellite patch's): the stitch must undo them.
            with self.server.lock:
                order = self.server.jitter_order
                k = order.setdefault(q["center"][0], len(order))
            dx, dy = ((3.0, -2.0), (-3.0, 2.0), (2.0, 3.0), (-2.0, -3.0))[k % 4]
            cx, cy = cx + dx, cy + dy
        layer = "road" if q["maptype"][0] == "roadmap" else "sat"
        if layer == "road":
            assert "feature:all|element:all|visibility:off" in q["style"]
            assert "feature:road|element:geometry|visibility:on|color:0x000000" in q["style"]
        else:
            assert q["format"] == ["png32"]
        img = self.server.world.crop(layer, cx - 320, cy - 320, 640, 640).copy()
        img[-20:] = 255                       # the logo and copyright strip
        return self.send(200, png(img))


@pytest.fixture(scope="module")
def server():
    if not os.path.isfile(TIF):
        pytest.skip("shared Vegas tile missing: %s" % TIF)
    rgb, _ = raster_to_rgb(open_raster(TIF, "tile"), TIF, "tile")
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    srv.daemon_threads = True
    srv.world = World(np.ascontiguousarray(rgb[:LOGO_ROW]))
    srv.lock = threading.Lock()
    srv.counts, srv.seen_urls, srv.fail_tiles = {}, [], set()
    srv.hole, srv.google_fail = None, False
    srv.google_jitter, srv.jitter_order = False, {}
    srv.bomb = png(np.zeros((9000, 9000), np.uint8))     # 81 Mpx that compress to ~80 kB
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    srv.base = "http://127.0.0.1:%d" % srv.server_address[1]
    yield srv
    srv.shutdown()
    srv.server_close()


@pytest.fixture
def srv(server):
    server.counts.clear()
    server.seen_urls.clear()
    server.fail_tiles.clear()
    server.hole, server.google_fail = None, False
    server.google_jitter, server.jitter_order = False, {}
    return server


def bbox_args(world, u0=300, v0=250, u1=1000, v1=900):
    lat_n, lon_w = world.latlon(u0, v0)
    lat_s, lon_e = world.latlon(u1, v1)
    return ["--bbox", repr(float(lat_s)), repr(float(lon_w)), repr(float(lat_n)),
            repr(float(lon_e))]


def fetch(srv, tmp_path, mode="ok", extra=(), cache="cache", out="bundle"):
    argv = (["fetch"] + bbox_args(srv.world) + ["--zoom", str(ZOOM), "--source", "xyz",
            "--url", srv.base + "/%s/{z}/{x}/{y}.png" % mode, "--out", str(tmp_path / out),
            "--cache", str(tmp_path / cache), "--retries", "2", "--backoff", "0.01",
            "--timeout", "0.5", "--rate", "1000", "--quiet"] + list(extra))
    return MAPS_CLI.main(argv)


def expected_view(srv, bundle, layer="sat"):
    """What the bundle should show: the world image sampled at every bundle pixel centre."""
    v, u = np.mgrid[0:bundle.height, 0:bundle.width]
    x, y = bundle.pixel_to_map(u, v)
    lat, lon = bundle.map_to_geo(x, y)
    wx, wy = mercator.latlon_to_world(lat, lon, ZOOM)
    src = srv.world.rgb if layer == "sat" else srv.world.road
    return cv2.remap(src, (wx - srv.world.x0 - 0.5).astype(np.float32),
                     (wy - srv.world.y0 - 0.5).astype(np.float32), cv2.INTER_LINEAR)


def check_matches_world(srv, bundle, max_shift_px=0.25, max_mean_diff=8.0):
    expect = cv2.cvtColor(expected_view(srv, bundle), cv2.COLOR_RGB2GRAY).astype(np.float32)
    got = cv2.cvtColor(bundle.satellite, cv2.COLOR_RGB2GRAY).astype(np.float32)
    inner = cv2.erode(bundle.satellite_valid.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    diff = np.abs(got - expect)[inner].mean()
    win = cv2.createHanningWindow(got.shape[::-1], cv2.CV_32F)
    (dx, dy), _ = cv2.phaseCorrelate(expect, got, win)
    print("bundle vs world: mean abs diff %.2f, shift (%.3f, %.3f) px" % (diff, dx, dy))
    assert diff < max_mean_diff
    assert np.hypot(dx, dy) < max_shift_px
    return diff


def cache_is_clean(cache):
    """Every cached file is a complete image; no partial download is left behind."""
    files = [os.path.join(d, f) for d, _, fs in os.walk(cache) for f in fs]
    for f in files:
        name = os.path.relpath(f, cache)
        assert re.fullmatch(r"[0-9a-f]{2}/[0-9a-f]{64}\.img", name), name   # hash names only
        assert name[:2] == name[3:5]
        fclient.decode_image(f, "cache")
    return len(files)


# ---------------------------------------------------------------- the good cases
def test_xyz_bundle_matches_the_world(srv, tmp_path, capsys):
    extra = ["--road-url", srv.base + "/road/{z}/{x}/{y}.png"]
    assert fetch(srv, tmp_path, extra=extra) == 0
    out = capsys.readouterr().out
    print(out)
    b = load_bundle(str(tmp_path / "bundle"))
    lat_c, lon_c = srv.world.latlon(650, 575)
    assert b.geo_origin[:2] == pytest.approx((float(lat_c), float(lon_c)), abs=1e-6)
    assert b.resolution == pytest.approx(mercator.ground_resolution(lat_c, ZOOM), rel=1e-3)
    assert b.satellite_valid.mean() > 0.99
    check_matches_world(srv, b)
    road_expect = expected_view(srv, b, "road") < 128
    agree = (road_expect == b.road).mean()
    print("road agreement %.3f" % agree)
    assert agree > 0.97
    assert cache_is_clean(str(tmp_path / "cache")) == sum(srv.counts.values())


def test_resolution_picks_the_smallest_fine_enough_zoom(srv, tmp_path):
    lat = float(srv.world.latlon(650, 575)[0])
    assert mercator.ground_resolution(lat, 19) == pytest.approx(0.2408, abs=1e-4)
    assert mercator.zoom_for_resolution(0.25, [lat - 0.001, lat + 0.001]) == 19
    assert mercator.zoom_for_resolution(0.24, [lat]) == 20
    assert mercator.zoom_for_resolution(0.49, [lat]) == 18
    assert mercator.zoom_for_resolution(0.49, [-0.01, 0.01]) == 19      # the equator decides
    argv = ["fetch"] + bbox_args(srv.world) + [
        "--resolution", "0.5", "--source", "xyz", "--url", srv.base + "/ok/{z}/{x}/{y}.png",
        "--out", str(tmp_path / "half"), "--cache", str(tmp_path / "cache"), "--quiet"]
    assert MAPS_CLI.main(argv) == 0
    b = load_bundle(str(tmp_path / "half"))
    assert b.resolution == 0.5
    assert srv.seen_urls and all("/ok/18/" in u for u in srv.seen_urls)
    check_matches_world(srv, b, max_shift_px=0.25, max_mean_diff=15.0)


def test_transient_failures_are_retried(srv, tmp_path):
    for mode in ("flaky500", "slow", "truncfirst"):
        srv.counts.clear()
        assert fetch(srv, tmp_path, mode, cache="c_" + mode, out="b_" + mode) == 0, mode
        assert max(srv.counts.values()) == 2 and min(srv.counts.values()) >= 1, mode
        check_matches_world(srv, load_bundle(str(tmp_path / ("b_" + mode))))
        cache_is_clean(str(tmp_path / ("c_" + mode)))


def test_interrupted_run_resumes_without_refetching(srv, tmp_path, capsys):
    assert fetch(srv, tmp_path, "ok", cache="probe", out="probe") == 0
    tiles = sorted({(int(u.split("/")[3]), int(u.split("/")[4].split(".")[0]))
                    for u in srv.seen_urls})
    srv.counts.clear()
    broken = tiles[len(tiles) // 2]
    srv.fail_tiles = {broken}                         # the run dies half-way
    assert fetch(srv, tmp_path, "ok") == 2
    err = capsys.readouterr().err
    assert "HTTP 500" in err and "gave up after 3 attempts" in err
    assert not (tmp_path / "bundle" / "map.yaml").exists()
    first = sum(srv.counts.values())
    srv.fail_tiles = set()
    assert fetch(srv, tmp_path, "ok") == 0
    print("%d tiles: first run %d requests, resumed run %d more"
          % (len(tiles), first, sum(srv.counts.values()) - first))
    # Every tile was downloaded exactly once over both runs, the broken one 3 + 1 times.
    for path, n in srv.counts.items():
        is_broken = path.endswith("/%d/%d.png" % broken)
        assert n == (4 if is_broken else 1), (path, n)
    assert len(srv.counts) == len(tiles)
    check_matches_world(srv, load_bundle(str(tmp_path / "bundle")))


# ---------------------------------------------------------------- failures
@pytest.mark.parametrize("mode, message", [
    ("e404", "not found (HTTP 404)"),
    ("always500", "server error HTTP 500"),
    ("html", "text/html, not an image"),
    ("htmlpng", "not a complete image"),
    ("trunc", "not a complete image"),
    ("e403", "HTTP 403"),
    ("short", "truncated body"),
    ("bomb", "over the limit of 4096 px"),
    ("big", "is 512x512 px, expected 256x256"),
    ("redirect", "plain http to a remote host is refused"),
])
def test_bad_answers_end_in_a_clear_error(srv, tmp_path, capsys, mode, message):
    assert fetch(srv, tmp_path, mode) == 2
    err = capsys.readouterr().err
    assert err.startswith("maps: error: ") and message in err, err
    assert srv.base in err                            # names the URL
    assert not (tmp_path / "bundle" / "map.yaml").exists()
    cache_is_clean(str(tmp_path / "cache"))
    retried = mode in ("always500", "htmlpng", "trunc", "short")
    assert max(srv.counts.values()) == (3 if retried else 1), srv.counts


def test_missing_tile_can_be_left_unknown(srv, tmp_path):
    assert fetch(srv, tmp_path, "ok", cache="probe", out="probe") == 0
    tiles = sorted({(int(u.split("/")[3]), int(u.split("/")[4].split(".")[0]))
                    for u in srv.seen_urls})
    srv.hole = tiles[len(tiles) // 2]
    assert fetch(srv, tmp_path, "hole", extra=["--missing", "unknown"]) == 0
    b = load_bundle(str(tmp_path / "bundle"))
    lost = 1.0 - b.satellite_valid.mean()
    print("one of %d tiles missing: %.1f %% unknown" % (len(tiles), 100 * lost))
    assert 0.3 / len(tiles) < lost < 1.5 / len(tiles)


def test_server_down(tmp_path, capsys):
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()                                         # nobody listens there now
    argv = ["fetch", "--bbox", "36.2", "-115.2", "36.201", "-115.199", "--zoom", "17",
            "--source", "xyz", "--url", "http://127.0.0.1:%d/{z}/{x}/{y}.png" % port,
            "--out", str(tmp_path / "b"), "--cache", str(tmp_path / "c"), "--retries", "1",
            "--backoff", "0.01", "--quiet"]
    assert MAPS_CLI.main(argv) == 2
    err = capsys.readouterr().err
    assert "connection refused" in err and "gave up after 2 attempts" in err, err


@pytest.mark.parametrize("args, message", [
    (["--bbox", "36.3", "-115.2", "36.2", "-115.1"], "inverted"),
    (["--bbox", "36.2", "-115.1", "36.3", "-115.2"], "inverted"),
    (["--bbox", "30", "-120", "40", "-100"], "over the limit of 10000"),
    (["--centre", "36.2", "-115.2"], "--size-m"),
])
def test_bad_boxes(tmp_path, capsys, args, message):
    argv = ["fetch"] + args + ["--zoom", "18", "--source", "xyz", "--url",
                               "https://127.0.0.1/{z}/{x}/{y}.png", "--out", str(tmp_path / "b"),
                               "--cache", str(tmp_path / "c"), "--quiet"]
    assert MAPS_CLI.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("maps: error: ") and message in err, err


def test_https_certificates_are_checked(server, tmp_path, capsys):
    """A self-signed certificate on 127.0.0.1 is refused: the default SSL context is used."""
    import shutil
    import ssl
    openssl = shutil.which("openssl")
    if openssl is None:
        pytest.skip("openssl not installed: cannot make a test certificate")
    key, cert = str(tmp_path / "k.pem"), str(tmp_path / "c.pem")
    subprocess.run([openssl, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", key,
                    "-out", cert, "-days", "1", "-subj", "/CN=127.0.0.1"], check=True,
                   capture_output=True, timeout=60)
    tls = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    for attr in ("world", "lock", "counts", "seen_urls", "fail_tiles", "hole", "google_fail",
                 "bomb", "google_jitter", "jitter_order"):
        setattr(tls, attr, getattr(server, attr))
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    ctx.load_cert_chain(cert, key)
    tls.socket = ctx.wrap_socket(tls.socket, server_side=True)
    threading.Thread(target=tls.serve_forever, daemon=True).start()
    try:
        argv = ["fetch"] + bbox_args(server.world) + [
            "--zoom", str(ZOOM), "--source", "xyz", "--url",
            "https://127.0.0.1:%d/ok/{z}/{x}/{y}.png" % tls.server_address[1],
            "--out", str(tmp_path / "b"), "--cache", str(tmp_path / "c"), "--quiet"]
        assert MAPS_CLI.main(argv) == 2
    finally:
        tls.shutdown()
        tls.server_close()
    err = capsys.readouterr().err
    assert "TLS failure" in err and "CERTIFICATE_VERIFY_FAILED" in err, err
    assert not (tmp_path / "b" / "map.yaml").exists()


def test_plain_http_to_a_remote_host_is_refused(tmp_path, capsys):
    argv = ["fetch", "--bbox", "36.2", "-115.2", "36.201", "-115.199", "--zoom", "17",
            "--source", "xyz", "--url", "http://tiles.invalid/{z}/{x}/{y}.png?key=%s" % KEY,
            "--out", str(tmp_path / "b"), "--cache", str(tmp_path / "c"), "--quiet"]
    assert MAPS_CLI.main(argv) == 2
    err = capsys.readouterr().err
    assert "plain http to a remote host is refused" in err and KEY not in err, err


def test_rate_limit(srv, tmp_path):
    client = fclient.ImageClient(str(tmp_path / "c"), rate=20.0, retries=0)
    t = time.monotonic()
    for k in range(6):
        client.get_image(srv.base + "/ok/19/%d/%d.png" % (int(srv.world.x0 // 256) + k,
                                                       int(srv.world.y0 // 256) + 1), (256, 256))
    elapsed = time.monotonic() - t
    print("6 requests at 20/s took %.3f s" % elapsed)
    assert elapsed >= 5 / 20.0 - 0.01
    assert client.stats["requests"] == 6


def test_centre_and_size_give_the_box():
    from satloc.fetch.area import area_from_centre, enu_bounds
    area = area_from_centre(36.2388, -115.1688, 400.0, 300.0)
    assert area.centre == pytest.approx((36.2388, -115.1688), abs=1e-7)
    x0, y0, x1, y1 = enu_bounds(area, area.centre + (0.0,), 0.25)
    assert (x1 - x0, y1 - y0) == (pytest.approx(400.0, abs=0.6), pytest.approx(300.0, abs=0.6))


def test_url_templates():
    from satloc.fetch.xyz import check_template, format_template
    assert format_template("https://{s}.t/{z}/{x}/{y}.png", 5, 3, 4, "abc") == \
        "https://b.t/5/3/4.png"
    assert format_template("https://t/{z}/{x}/{y}?k={key}", 1, 0, 1, key="K") == \
        "https://t/1/0/1?k=K"
    # Plain replacement: nothing else in the template is evaluated.
    assert format_template("https://t/{0.__class__}/{z}/{x}/{y}", 1, 0, 0) == \
        "https://t/{0.__class__}/1/0/0"
    with pytest.raises(fclient.FetchError, match="no key"):
        format_template("https://t/{z}/{x}/{y}?k={key}", 1, 0, 0)
    with pytest.raises(fclient.FetchError, match="missing {y}"):
        check_template("https://t/{z}/{x}.png")


def test_cache_key_ignores_the_key():
    a = fclient.cache_key("https://h/staticmap?center=1,2&key=AAA")
    b = fclient.cache_key("https://h/staticmap?center=1,2&key=BBB")
    c = fclient.cache_key("https://h/staticmap?center=1,3&key=AAA")
    assert a == b != c and len(a) == 64
    assert "AAA" not in fclient.redact("https://h/s?center=1,2&key=AAA")


# ---------------------------------------------------------------- google
def google_argv(srv, tmp_path, out="g", extra=()):
    return (["fetch"] + bbox_args(srv.world) + ["--zoom", str(ZOOM), "--source", "google",
            "--url", srv.base + "/staticmap", "--out", str(tmp_path / out), "--cache",
            str(tmp_path / "gcache"), "--rate", "1000", "--retries", "1", "--backoff", "0.01"]
            + list(extra))


def test_google_patches_are_stitched_and_the_key_never_leaks(srv, tmp_path):
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, "src"), PYENV_VERSION="system",
               SATLOC_MAPS_KEY=KEY)
    r = subprocess.run([MAPS] + google_argv(srv, tmp_path), capture_output=True, text=True,
                       env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    print(r.stdout.strip())
    assert any("key=" + KEY in u for u in srv.seen_urls)      # the key was really sent
    b = load_bundle(str(tmp_path / "g"))
    check_matches_world(srv, b, max_shift_px=0.3)
    agree = ((expected_view(srv, b, "road") < 128) == b.road)[b.satellite_valid].mean()
    print("google road agreement %.3f" % agree)
    assert agree > 0.95
    # The key is nowhere: not in the output, the bundle or the cache.
    assert KEY not in r.stdout + r.stderr
    for folder in ("g", "gcache"):
        for d, _, files in os.walk(tmp_path / folder):
            for f in files:
                with open(os.path.join(d, f), "rb") as fh:
                    assert KEY.encode() not in fh.read(), f
    # A failing run does not show it either.
    srv.google_fail = True
    r = subprocess.run([MAPS] + google_argv(srv, tmp_path, "g2", ["--cache",
                       str(tmp_path / "other")]), capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 2 and "server error HTTP 500" in r.stderr, r.stderr
    assert KEY not in r.stdout + r.stderr and "key=REDACTED" in r.stderr


def test_google_misplaced_patches_are_aligned_by_the_stitch(srv, tmp_path, monkeypatch):
    monkeypatch.setenv("SATLOC_MAPS_KEY", KEY)
    srv.google_jitter = True
    assert MAPS_CLI.main(google_argv(srv, tmp_path, extra=["--quiet"])) == 0
    assert len(srv.jitter_order) == 4
    with open(tmp_path / "g" / "fetch.yaml") as f:
        info = yaml.safe_load(f)
    print("google with misplaced patches: %s" % info)
    assert info["pairs_aligned"] == info["pairs"] == 6
    assert 3.0 < info["largest_correction_px"] < 4.2       # the 3.6 px offsets were found
    b = load_bundle(str(tmp_path / "g"))
    check_matches_world(srv, b, max_shift_px=0.3, max_mean_diff=3.0)


def test_google_needs_a_key(srv, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("SATLOC_MAPS_KEY", raising=False)
    assert MAPS_CLI.main(google_argv(srv, tmp_path, extra=["--quiet"])) == 2
    assert "needs an API key" in capsys.readouterr().err
    keyfile = tmp_path / "key.txt"
    keyfile.write_text("wrong-key\n")
    assert MAPS_CLI.main(google_argv(srv, tmp_path, extra=["--quiet", "--key-file",
                                                           str(keyfile)])) == 2
    err = capsys.readouterr().err
    assert "HTTP 403" in err and "is the API key valid" in err and "wrong-key" not in err
