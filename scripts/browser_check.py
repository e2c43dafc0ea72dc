#!/usr/bin/env python3
"""Checks pages written by `shac render RUN --out FILE.html` in a real browser (headless Chromium).

For each page: opens it from a file:// URL with no network, lets the viewer start, shows two
times, takes a screenshot at each through Chromium's DevTools protocol, and asserts that
- the page logged no JavaScript error (exceptions, console errors, the viewer's own error box)
  and, with the network switched off, asked for nothing but file: and data: URLs;
- the viewer is ready and its clock shows the step and time it was asked for;
- each screenshot is not blank: with the overlays hidden, enough pixels are body-coloured
  (saturated: max - min channel >= 50), unlike the sky, the ground and the grid, which are
  drawn in near-greys;
- the two screenshots differ (the body moved);
- playing advances the frame.

Standard library only. The DevTools protocol runs over a pipe (--remote-debugging-pipe: the
browser reads NUL-terminated JSON from fd 3 and writes to fd 4), so no port and no websocket
client are needed. The PNG screenshots are decoded here (8-bit RGB/RGBA, as Chromium writes them).

usage: browser_check.py [--chromium PATH] [--save DIR] [--size WxH] [--times T1,T2] PAGE.html [...]
"""

import argparse
import base64
import fcntl
import json
import os
import select
import struct
import subprocess
import sys
import tempfile
import time
import zlib

BODY_SATURATION = 50     # a pixel is body-coloured when max - min channel reaches this
MIN_BODY_FRACTION = 0.002  # share of body-coloured pixels a screenshot must have
MIN_CHANGED_FRACTION = 0.002  # share of pixels that must change between the two times
CHANGED_CHANNEL = 40     # a pixel changed when a channel differs by at least this


class Browser:
    """Headless Chromium driven over the DevTools pipe."""

    def __init__(self, chromium, profile):
        to_browser_r, self.to_browser = os.pipe()
        self.from_browser, from_browser_w = os.pipe()
        # The browser's ends move above fd 9, so that they cannot collide with fds 3 and 4.
        to_browser_r, from_browser_w = (self.lift(fd) for fd in (to_browser_r, from_browser_w))
        flags = [
            "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--mute-audio",
            "--remote-debugging-pipe", f"--user-data-dir={profile}", "about:blank",
        ]
        # Put the pipe ends on fd 3 (commands) and fd 4 (replies and events) of the browser.
        shell = f'exec "$0" "$@" 3<&{to_browser_r} 4>&{from_browser_w} {to_browser_r}<&- {from_browser_w}>&-'
        self.log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(["bash", "-c", shell, chromium, *flags], pass_fds=(to_browser_r, from_browser_w),
                                     stdout=self.log, stderr=self.log)
        os.close(to_browser_r)
        os.close(from_browser_w)
        self.buffer = b""
        self.next_id = 0
        self.events = []

    @staticmethod
    def lift(fd):
        high = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
        os.close(fd)
        return high

    def send(self, method, params=None, session=None, timeout=60):
        self.next_id += 1
        message = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self.to_browser, json.dumps(message).encode() + b"\0")
        deadline = time.time() + timeout
        while time.time() < deadline:
            reply = self.receive(deadline)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)
        raise TimeoutError(f"{method}: no reply in {timeout} s")

    def receive(self, deadline):
        while b"\0" not in self.buffer:
            left = deadline - time.time()
            if left <= 0 or not select.select([self.from_browser], [], [], left)[0]:
                raise TimeoutError("the browser did not answer")
            chunk = os.read(self.from_browser, 1 << 20)
            if not chunk:
                self.log.seek(0)
                raise RuntimeError("the browser exited:\n" + self.log.read().decode(errors="replace")[-3000:])
            self.buffer += chunk
        message, self.buffer = self.buffer.split(b"\0", 1)
        return json.loads(message)

    def close(self):
        try:
            self.send("Browser.close", timeout=10)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def decode_png(data):
    """(width, height, rows of RGB tuples' flat bytes) of an 8-bit RGB or RGBA PNG."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    width, height, depth, colour, _, _, interlace = header
    assert depth == 8 and colour in (2, 6) and interlace == 0, f"unsupported PNG {header}"
    channels = 3 if colour == 2 else 4
    raw = zlib.decompress(idat)
    stride = width * channels
    rows, previous = [], bytearray(stride)
    for y in range(height):
        kind = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for x in range(stride):
            a = line[x - channels] if x >= channels else 0
            b = previous[x]
            c = previous[x - channels] if x >= channels else 0
            if kind == 1:
                line[x] = (line[x] + a) & 255
            elif kind == 2:
                line[x] = (line[x] + b) & 255
            elif kind == 3:
                line[x] = (line[x] + (a + b) // 2) & 255
            elif kind == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line) if channels == 3 else bytes(v for i, v in enumerate(line) if i % 4 != 3))
        previous = line
    return width, height, rows


def body_fraction(rows):
    total = body = 0
    for row in rows:
        for i in range(0, len(row), 3):
            r, g, b = row[i], row[i + 1], row[i + 2]
            total += 1
            body += max(r, g, b) - min(r, g, b) >= BODY_SATURATION
    return body / total


def changed_fraction(rows_a, rows_b):
    total = changed = 0
    for ra, rb in zip(rows_a, rows_b):
        for i in range(0, len(ra), 3):
            total += 1
            changed += max(abs(ra[i] - rb[i]), abs(ra[i + 1] - rb[i + 1]), abs(ra[i + 2] - rb[i + 2])) >= CHANGED_CHANNEL
    return changed / total


def errors_in(events):
    out = []
    for e in events:
        method, params = e.get("method"), e.get("params", {})
        if method == "Runtime.exceptionThrown":
            d = params["exceptionDetails"]
            out.append("exception: " + d.get("exception", {}).get("description", d.get("text", "")))
        elif method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            out.append("console.error: " + " ".join(str(a.get("value", a.get("description", ""))) for a in params["args"]))
        elif method == "Network.requestWillBeSent" and not params["request"]["url"].startswith(("file:", "data:", "blob:")):
            out.append("network request: " + params["request"]["url"][:200])
        elif method == "Log.entryAdded" and params["entry"]["level"] == "error":
            out.append(f"log ({params['entry']['source']}): {params['entry']['text']}")
    return out


def check_page(browser, page, width, height, save, times=None):
    name = os.path.splitext(os.path.basename(page))[0]
    target = browser.send("Target.createTarget", {"url": "about:blank"})["targetId"]
    session = browser.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
    for domain in ("Runtime", "Log", "Page", "Network"):
        browser.send(f"{domain}.enable", session=session)
    # Offline: the page must need nothing but itself.
    browser.send("Network.emulateNetworkConditions", {"offline": True, "latency": 0, "downloadThroughput": -1, "uploadThroughput": -1}, session=session)
    browser.send("Page.bringToFront", session=session)  # a background tab gets no animation frames
    browser.send("Emulation.setDeviceMetricsOverride", {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False}, session=session)
    seen = len(browser.events)
    browser.send("Page.navigate", {"url": "file://" + os.path.abspath(page) + "#t=0"}, session=session)

    def evaluate(expression):
        result = browser.send("Runtime.evaluate", {"expression": expression, "returnByValue": True}, session=session)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    deadline = time.time() + 60
    while evaluate("location.protocol === 'file:' && (document.documentElement?.dataset.ready === '1' || window.shacErrors?.length > 0)") is not True:
        if time.time() > deadline:
            raise AssertionError(f"{page}: the viewer did not start within 60 s")
        time.sleep(0.2)
    if evaluate("document.documentElement.dataset.ready") != "1":
        errors = [f"viewer error: {e}" for e in evaluate("window.shacErrors")] + errors_in(browser.events[seen:])
        browser.send("Target.closeTarget", {"targetId": target})
        return errors, f"{page}: the viewer did not start"
    failures = []
    frames, dt = evaluate("[shacViewer.frames, shacViewer.dt]")
    duration = (frames - 1) * dt
    times = times or [0.0, round(min(2.0, 0.8 * duration), 3)]
    shots = []
    for t in times:
        evaluate(f"shacViewer.seek({t})")
        clock = evaluate("document.getElementById('clock').textContent")
        frame = evaluate("shacViewer.frame()")
        want = f"step {frame} /"
        if want not in clock or f"t = {frame * dt:.2f} s" not in clock:
            failures.append(f"t = {t}: the clock says {clock!r}, expected {want} … t = {frame * dt:.2f} s")
        if "return" not in evaluate("document.getElementById('returns').textContent"):
            failures.append(f"t = {t}: no return shown")
        if save:
            png = base64.b64decode(browser.send("Page.captureScreenshot", {"format": "png"}, session=session)["data"])
            with open(os.path.join(save, f"{name}_t{t:g}.png"), "wb") as f:
                f.write(png)
        # The pixel checks look at the 3-D view alone.
        evaluate("for (const id of ['hud', 'controls', 'help']) document.getElementById(id).hidden = true")
        png = base64.b64decode(browser.send("Page.captureScreenshot", {"format": "png"}, session=session)["data"])
        evaluate("for (const id of ['hud', 'controls', 'help']) document.getElementById(id).hidden = false")
        w, h, rows = decode_png(png)
        if (w, h) != (width, height):
            failures.append(f"t = {t}: screenshot is {w}×{h}, expected {width}×{height}")
        share = body_fraction(rows)
        if share < MIN_BODY_FRACTION:
            failures.append(f"t = {t}: blank screenshot: {share:.4%} body-coloured pixels (< {MIN_BODY_FRACTION:.2%})")
        shots.append((t, share, rows))
    # It plays: the frame advances by itself (watched for up to 5 s: a loaded machine renders
    # slowly, and a short episode loops).
    evaluate("shacViewer.seek(0); shacViewer.play()")
    played, waited = 0, 0.0
    while played == 0 and waited < 5:
        time.sleep(0.25)
        waited += 0.25
        played = evaluate("shacViewer.frame()")
    evaluate("shacViewer.pause()")
    if played == 0:
        failures.append("playing did not advance the frame in 5 s")
    changed = changed_fraction(shots[0][2], shots[1][2])
    if changed < MIN_CHANGED_FRACTION:
        failures.append(f"the screenshots at t = {times[0]} and {times[1]} s are the same ({changed:.4%} pixels changed)")
    page_errors = evaluate("window.shacErrors")
    failures += [f"viewer error: {e}" for e in page_errors]
    failures += errors_in(browser.events[seen:])
    browser.send("Target.closeTarget", {"targetId": target})
    summary = ", ".join(f"t = {t} s: {share:.2%} body pixels" for t, share, _ in shots)
    return failures, f"{page}: {frames} frames; {summary}; {changed:.2%} pixels changed; played to frame {played} in {waited:g} s"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("pages", nargs="+")
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    parser.add_argument("--save", help="also save each screenshot (with the overlays) into this folder")
    parser.add_argument("--size", default="960x540", help="viewport WxH in pixels")
    parser.add_argument("--times", help="the two times to show, T1,T2 in seconds (default: 0 and min(2, 0.8 x duration))")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    if args.save:
        os.makedirs(args.save, exist_ok=True)
    failed = False
    with tempfile.TemporaryDirectory(prefix="shac-browser-") as profile:
        browser = Browser(args.chromium, profile)
        try:
            browser.send("Target.setDiscoverTargets", {"discover": False})
            for page in args.pages:
                times = [float(t) for t in args.times.split(",")] if args.times else None
                failures, summary = check_page(browser, page, width, height, args.save, times)
                print(("FAIL " if failures else "ok   ") + summary)
                for f in failures:
                    print("     " + f)
                failed |= bool(failures)
        finally:
            browser.close()
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
