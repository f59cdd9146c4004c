#!/usr/bin/env python3
"""The operator's dashboard in a real browser (issue #15).

Starts `tagalong sim --serve --operator none`, drives headless Chromium through
chromedriver's W3C WebDriver HTTP API (Python's standard library only: no selenium, no
venv, nothing from PyPI), and checks:
  - the page loads, draws the map and the people as `[data-track-id]` elements;
  - a click on a person tags it: the page says so and `/api/state`'s target becomes that
    person; a click on an empty spot tags nobody and the page says why;
  - the stop button zeros the command through the safety supervisor, resume releases it;
  - a screenshot is saved and is not blank;
  - the token rules: with `--token` the page, the API and the WebSocket answer 401
    without it and work with it; a non-loopback address without a token is refused.
It also measures what docs/benchmarks.md reports (page load, update rate in the browser,
click-to-tag latency, the server's CPU while streaming) and writes them as JSON.

Usage: scripts/dashboard_browser_test.py --bin target/release/tagalong [--out DIR]
Everything binds to 127.0.0.1. Exit status 0 when every check passed.
"""

import argparse
import base64
import json
import os
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
import zlib

ELEMENT = "element-6066-11e4-a52e-4f735466cecf"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def http(method, url, body=None, headers=None, timeout=10):
    """One request; returns (status, parsed JSON or text)."""
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, method=method, headers=headers or {})
    if data is not None:
        req.add_header("Content-Type", "application/json")
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            status, text = r.status, r.read().decode()
    except urllib.error.HTTPError as e:
        status, text = e.code, e.read().decode()
    except OSError as e:  # refused, reset, timed out: not up (yet)
        return 0, str(e)
    try:
        return status, json.loads(text)
    except ValueError:
        return status, text


class Check:
    def __init__(self):
        self.failures = []

    def __call__(self, ok, what):
        print(("PASS " if ok else "FAIL ") + what, flush=True)
        if not ok:
            self.failures.append(what)
        return ok


class WebDriver:
    """The few W3C WebDriver commands the test needs."""

    def __init__(self, port, chromium, profile):
        self.base = f"http://127.0.0.1:{port}"
        caps = {
            "capabilities": {
                "alwaysMatch": {
                    "browserName": "chrome",
                    "goog:chromeOptions": {
                        "binary": chromium,
                        "args": [
                            "--headless=new",
                            "--no-sandbox",
                            "--disable-gpu",
                            "--no-first-run",
                            "--disable-background-networking",
                            "--disable-component-update",
                            "--disable-sync",
                            "--disable-dev-shm-usage",
                            f"--user-data-dir={profile}",
                            "--window-size=1400,900",
                        ],
                    },
                }
            }
        }
        status, r = http("POST", self.base + "/session", caps, timeout=60)
        if status != 200:
            raise RuntimeError(f"new session: {status} {r}")
        self.sid = r["value"]["sessionId"]

    def cmd(self, method, path, body=None, timeout=30):
        status, r = http(method, f"{self.base}/session/{self.sid}{path}", body, timeout=timeout)
        if status != 200:
            raise RuntimeError(f"{method} {path}: {status} {r}")
        return r["value"]

    def go(self, url):
        self.cmd("POST", "/url", {"url": url}, timeout=60)

    def js(self, script, *args):
        return self.cmd("POST", "/execute/sync", {"script": script, "args": list(args)})

    def find(self, css):
        v = self.cmd("POST", "/element", {"using": "css selector", "value": css})
        if ELEMENT not in v:
            raise RuntimeError(f"find {css}: {v}")
        return v[ELEMENT]

    def click(self, element):
        self.cmd("POST", f"/element/{element}/click", {})

    def click_at(self, x, y):
        """A real pointer click at viewport coordinates (CSS px)."""
        self.cmd("POST", "/actions", {"actions": [{
            "type": "pointer", "id": "mouse", "parameters": {"pointerType": "mouse"},
            "actions": [
                {"type": "pointerMove", "duration": 0, "origin": "viewport", "x": int(x), "y": int(y)},
                {"type": "pointerDown", "button": 0},
                {"type": "pointerUp", "button": 0},
            ]}]})
        self.cmd("DELETE", "/actions")

    def screenshot(self):
        return base64.b64decode(self.cmd("GET", "/screenshot"))

    def quit(self):
        try:
            http("DELETE", f"{self.base}/session/{self.sid}", timeout=10)
        except OSError:
            pass


def wait(pred, timeout, step=0.1):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        v = pred()
        if v:
            return v
        time.sleep(step)
    return None


def png_pixels(data):
    """Decode an 8-bit RGB/RGBA, non-interlaced PNG (what Chromium writes) to rows of bytes."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        chunk = data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", chunk)
            assert depth == 8 and ctype in (2, 6) and interlace == 0, (depth, ctype, interlace)
            bpp = 3 if ctype == 2 else 4
        elif kind == b"IDAT":
            idat += chunk
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return w, h, bpp, rows


def not_blank(png):
    """(ok, description): many colours, and a good share of pixels off the commonest one."""
    w, h, bpp, rows = png_pixels(png)
    counts = {}
    for y in range(0, h, 2):
        r = rows[y]
        for x in range(0, w, 2):
            px = r[x * bpp:x * bpp + 3]
            counts[px] = counts.get(px, 0) + 1
    total = sum(counts.values())
    top = max(counts.values())
    off = 1 - top / total
    return len(counts) >= 16 and off >= 0.05, f"{w}x{h}, {len(counts)} colours, {100 * off:.1f} % off the commonest"


def cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def dashboard_threads_cpu(pid):
    """CPU seconds of the server's own threads (named dashboard-*; the WebSocket writers)."""
    total = 0.0
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/comm") as f:
                if not f.read().startswith("dashboard-"):
                    continue
            with open(f"/proc/{pid}/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except OSError:  # a connection thread that just ended
            pass
    return total


def cpu_share(pid, seconds):
    """(whole process, the dashboard's threads) CPU over `seconds`, in cores."""
    c0, d0, t0 = cpu_seconds(pid), dashboard_threads_cpu(pid), time.monotonic()
    time.sleep(seconds)
    dt = time.monotonic() - t0
    return (cpu_seconds(pid) - c0) / dt, (dashboard_threads_cpu(pid) - d0) / dt


def start_server(binary, port, out, extra=()):
    cmd = [binary, "sim", "--serve", f"127.0.0.1:{port}", "--operator", "none",
           "--duration", "900", "--out", out, *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return proc


def ws_status(port, path):
    """The status line a WebSocket upgrade gets."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall((f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                   "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                   "Sec-WebSocket-Version: 13\r\n\r\n").encode())
        return s.recv(4096).split(b"\r\n", 1)[0].decode()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default="target/release/tagalong")
    ap.add_argument("--out", default=None, help="folder for the screenshot and measurements")
    ap.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    ap.add_argument("--chromedriver", default=shutil.which("chromedriver") or "/usr/bin/chromedriver")
    ap.add_argument("--measure-s", type=float, default=8.0, help="seconds per rate/CPU measurement")
    a = ap.parse_args()
    out = a.out or tempfile.mkdtemp(prefix="tagalong-dash-")
    os.makedirs(out, exist_ok=True)
    check = Check()
    procs, driver = [], None
    results = {}
    try:
        # A non-loopback address without a token is refused at start, with a clear error.
        r = subprocess.run([a.bin, "sim", "--serve", "0.0.0.0:0", "--duration", "1",
                            "--out", os.path.join(out, "refused")],
                           capture_output=True, text=True, timeout=120)
        check(r.returncode != 0 and "--token" in r.stderr,
              f"non-loopback without a token is refused ({r.stderr.strip().splitlines()[:1]})")

        port = free_port()
        server = start_server(a.bin, port, os.path.join(out, "run"))
        procs.append(server)
        base = f"http://127.0.0.1:{port}"
        st = wait(lambda: http("GET", base + "/api/state")[0] == 200, 120, 0.2)
        if not check(bool(st), "the server answers /api/state"):
            raise SystemExit(1)

        dport = free_port()
        procs.append(subprocess.Popen([a.chromedriver, f"--port={dport}"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        ready = wait(lambda: _ready(dport), 30, 0.2)
        if not check(bool(ready), "chromedriver is ready"):
            raise SystemExit(1)
        profile = tempfile.mkdtemp(prefix="tagalong-chromium-")
        driver = WebDriver(dport, a.chromium, profile)

        t0 = time.monotonic()
        driver.go(base + "/")
        nav = driver.js("const n = performance.getEntriesByType('navigation')[0];"
                        "return n ? n.loadEventEnd - n.startTime : null;")
        people = wait(lambda: driver.js(
            "return document.querySelectorAll('#people-layer [data-track-id]').length"), 60)
        first_draw = time.monotonic() - t0
        check(bool(people), f"the page shows the people as [data-track-id] elements ({people})")
        results["page_load_ms"] = nav
        results["first_people_drawn_s"] = round(first_draw, 3)
        check(bool(driver.js("return document.querySelector('#grid-layer image') !== null")),
              "the map is drawn")

        # A click on an empty spot of the map tags nobody, and the page says why.
        spot = driver.js("""
            const svg = document.getElementById('map'), world = document.getElementById('world');
            const box = svg.getBoundingClientRect(), m = world.getScreenCTM();
            const people = [...document.querySelectorAll('#people-layer [data-track-id]')].map(
                g => [Number(g.dataset.x), Number(g.dataset.y)]);
            const inv = m.inverse();
            let best = null;
            for (let fy = 0.1; fy < 0.95; fy += 0.1) for (let fx = 0.05; fx < 0.96; fx += 0.05) {
              const p = svg.createSVGPoint(); p.x = box.left + fx * box.width; p.y = box.top + fy * box.height;
              const q = p.matrixTransform(inv);
              const d = Math.min(...people.map(([x, y]) => Math.hypot(x - q.x, y - q.y)), 1e9);
              if (!best || d > best[2]) best = [p.x, p.y, d];
            }
            return best;""")
        driver.click_at(spot[0], spot[1])
        why = wait(lambda: _result(driver, "refused"), 10)
        check(bool(why) and "nobody" in why, f"a click on an empty spot ({spot[2]:.1f} m from anyone) tags nobody and says why: {why!r}")

        # Click a person: the page says it tagged them and the stack's target becomes them.
        # A click on a person tags the camera-seen person nearest it (within 1.5 m); one the
        # camera does not see tags nobody, and the page says why. Try the people in turn,
        # reading the list afresh each round, until a click makes the clicked person the
        # stack's target (strict: the same id in /api/state).
        tagged, t_start, attempts = None, time.monotonic(), []
        while tagged is None and time.monotonic() - t_start < 60:
            # The people in view (the map follows the robot; someone off the view cannot be
            # clicked).
            ids = driver.js("""
                const m = document.getElementById('map').getBoundingClientRect();
                return [...document.querySelectorAll('#people-layer [data-track-id]')].filter(g => {
                  const r = g.getBoundingClientRect(), x = r.left + r.width / 2, y = r.top + r.height / 2;
                  return x > m.left && x < m.right && y > m.top && y < m.bottom;
                }).map(g => Number(g.getAttribute('data-track-id')));""")
            for pid in ids:
                try:
                    driver.js("document.getElementById('tag-result').textContent='';"
                              "document.getElementById('tag-result').className='';")
                    driver.click(driver.find(f'#people-layer [data-track-id="{pid}"] circle'))
                except RuntimeError as e:
                    # Another marker over this one (people close together): click where
                    # it is, as a person would, and let the page decide who was hit.
                    c = driver.js("const g = document.querySelector(arguments[0]);"
                                  "if (!g) return null; const r = g.getBoundingClientRect();"
                                  "return [r.left + r.width / 2, r.top + r.height / 2];",
                                  f'#people-layer [data-track-id="{pid}"]')
                    if c is None:
                        attempts.append((pid, f"gone before the click: {str(e)[:60]}"))
                        continue
                    try:
                        driver.click_at(c[0], c[1])
                    except RuntimeError as e2:
                        attempts.append((pid, f"click did not land: {str(e2)[:60]}"))
                        continue
                res = wait(lambda: _result(driver, "ok") or _result(driver, "refused"), 10)
                attempts.append((pid, res))
                if res and _result(driver, "ok") and wait(lambda: _target_is(base, pid), 3):
                    tagged = pid
                    break
            time.sleep(0.5)
        for pid, res in attempts[-12:]:
            print(f"  person {pid}: {res!r}")
        results["tag_attempts"] = len(attempts)
        # A click on a camera box tags by pixel: the box's image track becomes the target's.
        cam, t_cam = None, time.monotonic()
        while cam is None and time.monotonic() - t_cam < 30:
            box = driver.js("""
                const r = document.querySelector('#camera-tracks [data-image-track-id]');
                if (!r) return null; const b = r.getBoundingClientRect();
                return [Number(r.getAttribute('data-image-track-id')), b.left + b.width / 2, b.top + b.height / 2];""")
            if box is None:
                time.sleep(0.3)
                continue
            driver.js("document.getElementById('tag-result').className='';")
            driver.click_at(box[1], box[2])
            res = wait(lambda: _result(driver, "ok") or _result(driver, "refused"), 10)
            if _result(driver, "ok") and wait(lambda: http("GET", base + "/api/state")[1]["target"]["image_track_id"] == box[0], 3):
                cam = (box[0], res)
            else:
                time.sleep(0.3)
        check(cam is not None, f"a click on a camera box tags its image track ({cam})")

        # Update rate in the browser, and the server's CPU with the page streaming.
        m0, b0 = driver.js("return [window.tagalongStats.messages, window.tagalongStats.bytes]")
        cpu_streaming = cpu_share(server.pid, a.measure_s)
        m1, b1 = driver.js("return [window.tagalongStats.messages, window.tagalongStats.bytes]")
        results["message_kib"] = round((b1 - b0) / max(m1 - m0, 1) / 1024, 1)
        results["browser_updates_hz"] = round((m1 - m0) / a.measure_s, 2)
        results["page_rate_hz_5s"] = round(driver.js("return window.tagalongStats.rateHz"), 2)
        results["server_cpu_streaming"] = round(cpu_streaming[0], 4)
        results["server_threads_cpu_streaming"] = round(cpu_streaming[1], 4)
        check(results["browser_updates_hz"] >= 5, f"the page updates at the control rate ({results['browser_updates_hz']} Hz)")

        check(tagged is not None, f"clicking person {tagged} made it the stack's target (/api/state)")
        lat = wait(lambda: driver.js("return window.tagalongStats.tagLatencyMs"), 5)
        reply = driver.js("return window.tagalongStats.tagReplyMs")
        results["click_to_tag_ms"] = lat
        results["tag_reply_ms"] = reply
        status, state = http("GET", base + "/api/state")
        check(state["target"]["state"] not in ("untagged",), f"target state {state['target']['state']}")
        shot = driver.screenshot()
        path = os.path.join(out, "dashboard.png")
        with open(path, "wb") as f:
            f.write(shot)
        ok, desc = not_blank(shot)
        check(ok, f"the screenshot {path} is not blank ({desc})")

        # Stop zeros the command through the supervisor; resume releases it.
        driver.click(driver.find("#stop"))
        stopped = wait(lambda: (lambda s: s["safety"]["state"] == "operator_stop" and s["command"] == [0.0, 0.0] and s)(http("GET", base + "/api/state")[1]), 10)
        check(bool(stopped), "the stop button zeros the command through the safety supervisor")
        driver.click(driver.find("#resume"))
        resumed = wait(lambda: http("GET", base + "/api/state")[1]["safety"]["state"] != "operator_stop", 10)
        check(bool(resumed), "resume releases the stop")

        # Pause holds simulated time; step advances one tick.
        driver.click(driver.find("#pause"))
        time.sleep(0.5)
        t_a = http("GET", base + "/api/state")[1]["t"]
        time.sleep(1.0)
        t_b = http("GET", base + "/api/state")[1]["t"]
        check(t_a == t_b, f"pause holds simulated time ({t_a} → {t_b})")
        driver.click(driver.find("#step"))
        t_c = wait(lambda: (lambda t: t if t > t_b else None)(http("GET", base + "/api/state")[1]["t"]), 5)
        check(t_c is not None and abs(t_c - t_b - 0.1) < 0.051, f"step runs one tick ({t_b} → {t_c})")
        driver.click(driver.find("#play"))

        # The server's CPU with no page streaming, for the difference.
        driver.go("about:blank")
        time.sleep(1.0)
        idle = cpu_share(server.pid, a.measure_s)
        results["server_cpu_idle_page"] = round(idle[0], 4)
        results["server_threads_cpu_idle_page"] = round(idle[1], 4)

        # The token rules, on a second server.
        tport = free_port()
        tserver = start_server(a.bin, tport, os.path.join(out, "run-token"), ["--token", "t0ken"])
        procs.append(tserver)
        tbase = f"http://127.0.0.1:{tport}"
        wait(lambda: http("GET", tbase + "/api/state?token=t0ken")[0] == 200, 120, 0.2)
        check(http("GET", tbase + "/api/state")[0] == 401, "with --token, /api/state without it is 401")
        check(http("POST", tbase + "/api/stop", {})[0] == 401, "with --token, /api/stop without it is 401")
        check(http("POST", tbase + "/api/tag", {"track_id": 1})[0] == 401, "with --token, /api/tag without it is 401")
        check(http("GET", tbase + "/api/state", headers={"Authorization": "Bearer t0ken"})[0] == 200,
              "with --token, the bearer header is accepted")
        check(" 401 " in ws_status(tport, "/ws") + " ", "with --token, the WebSocket without it is 401")
        check(" 101 " in ws_status(tport, "/ws?token=t0ken"), "with --token, the WebSocket with it upgrades")
        driver.go(tbase + "/")
        body = driver.js("return document.body.innerText")
        check("token" in body and not driver.js("return !!document.getElementById('map')"),
              "with --token, the page without it is refused")
        driver.go(tbase + "/?token=t0ken")
        n = wait(lambda: driver.js("return document.querySelectorAll('#people-layer [data-track-id]').length"), 60)
        check(bool(n), f"with --token, the page with ?token= streams ({n} people)")
    finally:
        if driver:
            driver.quit()
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
    results["failures"] = check.failures
    with open(os.path.join(out, "dashboard-measurements.json"), "w") as f:
        json.dump(results, f, indent=2)
    print(json.dumps(results, indent=2))
    if check.failures:
        print(f"{len(check.failures)} check(s) failed", file=sys.stderr)
        return 1
    return 0


def _ready(port):
    try:
        s, r = http("GET", f"http://127.0.0.1:{port}/status", timeout=2)
        return s == 200 and r["value"]["ready"]
    except OSError:
        return False


def _result(driver, cls):
    text = driver.js("const d = document.getElementById('tag-result');"
                     "return d.className === arguments[0] ? d.textContent : null;", cls)
    return text or None


def _target_is(base, pid):
    s, state = http("GET", base + "/api/state")
    return s == 200 and state["target"]["track_id"] == pid and state


if __name__ == "__main__":
    sys.exit(main())
