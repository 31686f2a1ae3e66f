#!/usr/bin/python3
"""Checks the pages of `topomatch view` and `batch --report` in a real browser.

Debian's chromium runs headless (WebGL through SwiftShader) and is driven over the DevTools
protocol on a pipe (--remote-debugging-pipe: JSON messages ended by NUL on fds 3 and 4), so
nothing beyond the standard library is needed.

  browser_check.py pair PAGE.html MAP.txt [--screenshot OUT.png] [--errors] [--rival]
      the page loads with no console error and no exception; a screenshot has the shapes on
      both halves; a click on the source marks the image the map file gives, a click on the
      target marks a source point; with --errors the error view is there and can be chosen;
      with --rival a click with the rival map chosen marks the image MAP.rival.txt gives
  browser_check.py report INDEX.html SUMMARY.tsv
      every pair of the summary is a row with its error; a click on the "error" heading sorts
      the rows by error, a second the other way

Exit 0 when every check passes, 1 with a line per failure, 2 on bad usage.
"""
import argparse
import base64
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import zlib


class Browser:
    """One headless chromium, spoken to over the DevTools pipe."""

    def __init__(self, width=1200, height=600):
        exe = shutil.which("chromium") or shutil.which("chromium-browser")
        if not exe:
            raise RuntimeError("chromium is not installed (apt-get install chromium)")
        self.profile = tempfile.mkdtemp(prefix="topomatch-chromium-")
        to_chrome_r, self.to_chrome = os.pipe()
        self.from_chrome, from_chrome_w = os.pipe()

        def wire():  # in the child: fd 3 is what it reads, fd 4 what it writes
            a, b = os.dup(to_chrome_r), os.dup(from_chrome_w)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.proc = subprocess.Popen(
            [exe, "--headless=new", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
             "--enable-unsafe-swiftshader", "--remote-debugging-pipe", "--no-first-run",
             "--user-data-dir=" + self.profile, "--window-size=%d,%d" % (width, height), "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            preexec_fn=wire, close_fds=False)  # fds 3 and 4 stay open in the child
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self.buffer = b""
        self.next_id = 0
        self.events = []
        self.session = None
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        self.session = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log"):
            self.call(domain + ".enable")
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})

    def _read(self, deadline):
        while b"\0" not in self.buffer:
            if time.time() > deadline:
                raise RuntimeError("chromium did not answer in time")
            chunk = os.read(self.from_chrome, 1 << 20)
            if not chunk:
                raise RuntimeError("chromium closed the pipe (exit code %s)" % self.proc.poll())
            self.buffer += chunk
        message, self.buffer = self.buffer.split(b"\0", 1)
        return json.loads(message)

    def call(self, method, params=None, timeout=60):
        self.next_id += 1
        message = {"id": self.next_id, "method": method, "params": params or {}}
        if self.session and not method.startswith("Target."):
            message["sessionId"] = self.session
        os.write(self.to_chrome, json.dumps(message).encode() + b"\0")
        deadline = time.time() + timeout
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError("%s: %s" % (method, reply["error"].get("message")))
                return reply.get("result", {})
            if "method" in reply:
                self.events.append(reply)

    def evaluate(self, expression):
        result = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True, "awaitPromise": True})
        if "exceptionDetails" in result:
            raise RuntimeError("page script: %s" % result["exceptionDetails"].get("text"))
        return result["result"].get("value")

    def open(self, path, timeout=60):
        self.events = []
        self.call("Page.navigate", {"url": "file://" + os.path.abspath(path)})
        deadline = time.time() + timeout
        while time.time() < deadline:
            if self.evaluate("document.body && document.body.dataset.ready === '1'"):
                return
            time.sleep(0.2)
        raise RuntimeError("%s: not ready after %d s" % (path, timeout))

    def click(self, x, y):
        for kind in ("mouseMoved", "mousePressed", "mouseReleased"):
            params = {"type": kind, "x": x, "y": y, "button": "left" if kind != "mouseMoved" else "none"}
            if kind != "mouseMoved":
                params["clickCount"] = 1
            self.call("Input.dispatchMouseEvent", params)
        time.sleep(0.3)

    def console_errors(self):
        """Exceptions, console.error calls and error log entries seen so far."""
        out = []
        for e in self.events:
            m, p = e.get("method"), e.get("params", {})
            if m == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                out.append("exception: %s %s" % (d.get("text"), d.get("exception", {}).get("description", "")))
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append("console.%s: %s" % (p["type"], " ".join(str(a.get("value", a.get("description"))) for a in p.get("args", []))))
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                out.append("log: %s" % p["entry"].get("text"))
        return out

    def screenshot(self):
        return base64.b64decode(self.call("Page.captureScreenshot", {"format": "png"})["data"])

    def close(self):
        try:
            self.call("Browser.close", timeout=10)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        shutil.rmtree(self.profile, ignore_errors=True)


def decode_png(data):
    """(width, height, channels, rows of bytes) of an 8-bit RGB or RGBA PNG, not interlaced."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    at, idat, width = 8, b"", None
    while at < len(data):
        size, kind = struct.unpack(">I4s", data[at:at + 8])
        body = data[at + 8:at + 8 + size]
        if kind == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 8 or colour not in (2, 6) or interlace:
                raise ValueError("PNG of depth %d, colour type %d, interlace %d" % (depth, colour, interlace))
            channels = 3 if colour == 2 else 4
        elif kind == b"IDAT":
            idat += body
        at += 12 + size
    raw, stride, rows, previous = zlib.decompress(idat), width * channels, [], bytearray(width * channels)
    for y in range(height):
        kind, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            left = line[i - channels] if i >= channels else 0
            up, corner = previous[i], previous[i - channels] if i >= channels else 0
            if kind == 1:
                line[i] = (line[i] + left) & 255
            elif kind == 2:
                line[i] = (line[i] + up) & 255
            elif kind == 3:
                line[i] = (line[i] + (left + up) // 2) & 255
            elif kind == 4:
                p = left + up - corner
                pa, pb, pc = abs(p - left), abs(p - up), abs(p - corner)
                line[i] = (line[i] + (left if pa <= pb and pa <= pc else up if pb <= pc else corner)) & 255
        rows.append(bytes(line))
        previous = line
    return width, height, channels, rows


def coloured_pixels(png, x0, x1, y0, y1):
    """Pixels in [x0, x1) x [y0, y1) that are neither white nor grey (the shapes are coloured)."""
    width, height, channels, rows = decode_png(png)
    count = 0
    for y in range(max(0, y0), min(height, y1)):
        row = rows[y]
        for x in range(max(0, x0), min(width, x1)):
            r, g, b = row[x * channels], row[x * channels + 1], row[x * channels + 2]
            if max(r, g, b) - min(r, g, b) > 30:
                count += 1
    return count


def read_map(path):
    out = {}
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            a, b = line.split()[:2]
            out[int(a)] = int(b)
    return out


def check_pair(browser, page, map_path, screenshot, errors_view, rival_view):
    failures = []
    browser.open(page)
    png = browser.screenshot()
    width, height, _, _ = decode_png(png)
    top = browser.evaluate("document.getElementById('bar').offsetHeight")  # below the bar of text
    left = coloured_pixels(png, 0, width // 2, top, height)
    right = coloured_pixels(png, width // 2, width, top, height)
    print("browser_check: %s: %d coloured pixels on the source's half, %d on the target's" % (page, left, right))
    if left < 2000 or right < 2000:
        failures.append("%s: a half of the screenshot shows no shape (%d and %d coloured pixels)" % (page, left, right))
    mapping = read_map(map_path)
    # A click on the vertex nearest the viewer picks that very vertex (the ray's arithmetic,
    # the bar's offset included) and marks the image the map file gives.
    x, y, front = browser.evaluate("topomatchView.frontPoint('source')")
    browser.click(x, y)
    picked = browser.evaluate("Object.assign({}, document.getElementById('picked').dataset)")
    s, t = int(picked.get("sourceVertex", -1)), int(picked.get("targetVertex", -1))
    print("browser_check: click at (%.0f, %.0f) on source vertex %d: vertex %d marked at target vertex %d (the map: %s)"
          % (x, y, front, s, t, mapping.get(s)))
    if s != front:
        failures.append("%s: the click on source vertex %d picked vertex %d" % (page, front, s))
    if s < 0 or mapping.get(s) != t:
        failures.append("%s: the click on the source marked %d -> %d, the map says %s" % (page, s, t, mapping.get(s)))
    x, y, front = browser.evaluate("topomatchView.frontPoint('target')")
    browser.click(x, y)
    picked = browser.evaluate("Object.assign({}, document.getElementById('picked').dataset)")
    print("browser_check: click on target vertex %d: %s" % (front, picked))
    if picked.get("side") != "target" or "sourceVertex" not in picked or int(picked.get("targetVertex", -1)) != front:
        failures.append("%s: the click on target vertex %d marked %s" % (page, front, picked))
    if rival_view:
        rival = read_map(os.path.join(os.path.dirname(map_path), os.path.basename(map_path)[:-4] + ".rival.txt"))
        if browser.evaluate("document.querySelector('input[value=rival]').disabled"):
            failures.append("%s: the rival map cannot be chosen" % page)
        browser.evaluate("document.querySelector('input[value=rival]').click()")
        x, y, _ = browser.evaluate("topomatchView.frontPoint('source')")
        browser.click(x, y)
        picked = browser.evaluate("Object.assign({}, document.getElementById('picked').dataset)")
        s, t = int(picked.get("sourceVertex", -1)), int(picked.get("targetVertex", -1))
        print("browser_check: rival map: vertex %d marked at target vertex %d (the rival map: %s)" % (s, t, rival.get(s)))
        if s < 0 or rival.get(s) != t:
            failures.append("%s: with the rival map the click marked %d -> %d, the rival map says %s" % (page, s, t, rival.get(s)))
    if errors_view:
        if not browser.evaluate("!document.querySelector('input[value=error]').disabled"):
            failures.append("%s: no error view though a ground truth was given" % page)
        browser.evaluate("document.querySelector('input[value=error]').click()")
        time.sleep(0.3)
        if browser.evaluate("document.getElementById('legend').style.display") != "inline":
            failures.append("%s: the error view shows no legend" % page)
    if screenshot:  # for a picture: the sparse matches shown and a point marked
        browser.evaluate("document.getElementById('lines').click()")
        browser.evaluate("document.querySelector('input[value=map]').click()")
        x, y, _ = browser.evaluate("topomatchView.frontPoint('source')")
        browser.click(x, y)
        with open(screenshot, "wb") as f:
            f.write(browser.screenshot())
    failures += ["%s: %s" % (page, e) for e in browser.console_errors()]
    return failures


def check_report(browser, index, summary):
    failures = []
    with open(summary) as f:
        header = f.readline().rstrip("\n").split("\t")
        rows = [dict(zip(header, line.rstrip("\n").split("\t"))) for line in f if line.strip()]
    browser.open(index)
    listed = browser.evaluate("Array.from(document.querySelectorAll('#pairs tbody tr')).map(r => "
                              "[r.cells[1].textContent, r.cells[3].dataset.sort])")
    names = [n for n, _ in listed]
    print("browser_check: %s lists %d pairs: %s" % (index, len(listed), ", ".join(names)))
    for r in rows:
        if r["name"] not in names:
            failures.append("%s: pair %s is not listed" % (index, r["name"]))
            continue
        shown = dict(listed)[r["name"]]
        if r.get("mean_error", "-") not in ("-", "") and abs(float(shown or "nan") - float(r["mean_error"])) > 1e-6:
            failures.append("%s: %s shows error %s, the summary %s" % (index, r["name"], shown, r["mean_error"]))
    box = browser.evaluate("(() => { const th = Array.from(document.querySelectorAll('#pairs th'))"
                           ".find(h => h.textContent === 'error'); const b = th.getBoundingClientRect(); "
                           "return [b.left + b.width / 2, b.top + b.height / 2]; })()")
    for order in ("ascending", "descending"):
        browser.click(box[0], box[1])
        errors = browser.evaluate("Array.from(document.querySelectorAll('#pairs tbody tr')).map(r => r.cells[3].dataset.sort)")
        known = [float(e) for e in errors if e]
        wanted = sorted(known, reverse=order == "descending")
        print("browser_check: after a click on 'error' (%s): %s" % (order, " ".join("%.4f" % e for e in known)))
        if known != wanted:
            failures.append("%s: a click on 'error' did not sort the rows %s" % (index, order))
    failures += ["%s: %s" % (index, e) for e in browser.console_errors()]
    return failures


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("pair")
    p.add_argument("page")
    p.add_argument("map")
    p.add_argument("--screenshot")
    p.add_argument("--errors", action="store_true")
    p.add_argument("--rival", action="store_true")
    r = sub.add_parser("report")
    r.add_argument("index")
    r.add_argument("summary")
    a = parser.parse_args()
    try:
        browser = Browser()
    except RuntimeError as e:
        print("browser_check: %s" % e, file=sys.stderr)
        return 2
    try:
        if a.what == "pair":
            failures = check_pair(browser, a.page, a.map, a.screenshot, a.errors, a.rival)
        else:
            failures = check_report(browser, a.index, a.summary)
    except RuntimeError as e:
        failures = [str(e)]
    finally:
        browser.close()
    for f in failures:
        print("browser_check: FAILED: %s" % f, file=sys.stderr)
    if not failures:
        print("browser_check: %s: every check passed" % a.what)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
