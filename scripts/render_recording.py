"""Render a rerun recording in the web viewer in headless Chromium and save screenshots.

Usage::

    .venv/bin/python scripts/render_recording.py runs/quickstart-7.rrd --out docs/img/quickstart.png
    .venv/bin/python scripts/render_recording.py REC.rrd --out shots/rec.png --shots 3 --every 10

The recording is served with ``rerun --serve-web --bind 127.0.0.1`` (the web viewer over HTTP
and the recording over gRPC, both on free local ports) and opened in Debian's ``chromium``,
headless, with ``&renderer=webgl`` (WebGPU does not start in headless Chromium). The page is
driven over the Chrome DevTools protocol on a pipe (``--remote-debugging-pipe``: JSON messages
separated by NUL bytes on file descriptors 3 and 4), so no extra package is needed. After
``--wait`` seconds (the viewer loads its WebAssembly bundle, then streams the recording) and
once the page has stopped changing (at most ``--timeout`` seconds more: the time cursor follows
the end of the recording, so a loaded viewer is still) the page is captured as PNG; with
``--shots N`` further captures follow every ``--every`` seconds, named ``<stem>-1.png`` ...
The recording loads in a small window (software rendering costs per pixel, and the viewer
ingests data between frames), compacted first with ``rerun rrd optimize``; the window is then
enlarged to ``--size`` for the screenshots. The viewer opens with the recording's default
blueprint; the recorder's blueprint puts the time cursor at the end of the mission.

Install Chromium on Debian with ``apt-get install -y chromium``. Exit codes: 0 written,
2 bad arguments, 3 Chromium or rerun missing or failing.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import functools
import http.server
import json
import logging
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

log = logging.getLogger("render_recording")

EXIT_USAGE, EXIT_TOOL = 2, 3
#: Seconds at the final window size before the first screenshot (the views lay out again).
SETTLE = 8.0


class RenderError(RuntimeError):
    """Chromium or the rerun server did not start or answer."""


def find_chromium(explicit: str | None = None) -> str | None:
    """The Chromium executable: ``explicit``, ``$CHROMIUM`` or the first on ``PATH``."""
    for name in (explicit, os.environ.get("CHROMIUM"), "chromium", "chromium-browser",
                 "google-chrome"):
        if name and (path := shutil.which(name)):
            return path
    return None


def find_rerun(explicit: str | None = None) -> str | None:
    """The ``rerun`` CLI: ``explicit``, next to this Python, or on ``PATH``."""
    if explicit:
        return shutil.which(explicit)
    beside = Path(sys.executable).with_name("rerun")
    return str(beside) if beside.exists() else shutil.which("rerun")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_http(url: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while True:
        try:
            with urllib.request.urlopen(url, timeout=2) as response:
                if response.status == 200:
                    return
        except OSError:
            pass
        if time.monotonic() > deadline:
            raise RenderError(f"the rerun web viewer did not answer at {url} in {timeout:.0f} s")
        time.sleep(0.3)


def _stop(proc: subprocess.Popen) -> None:
    """Terminate a process started in its own session, with its children."""
    if proc.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


class _FileHandler(http.server.SimpleHTTPRequestHandler):
    """Serves one directory with CORS allowed: the viewer page and the file differ in port."""

    def end_headers(self) -> None:
        self.send_header("Access-Control-Allow-Origin", "*")
        super().end_headers()

    def log_message(self, format: str, *args: object) -> None:
        log.debug(format, *args)


@contextlib.contextmanager
def serve(rrd: Path, rerun: str, home: Path, *, proxy: bool = False) -> Iterator[tuple[str, str]]:
    """Serve ``rrd`` and the web viewer on 127.0.0.1; yield the viewer URL (``renderer=webgl``)
    and the gRPC proxy URL (empty without ``proxy``).

    The recording is served over plain HTTP from its folder and handed to the viewer as a
    ``url=`` it can load directly. Without ``proxy`` ``rerun --serve-web`` then hosts only the
    viewer; with it, also its gRPC proxy, which the page opens as a second ``url=``, so that an
    SDK can send the viewer blueprints while it shows the recording.
    """
    handler = functools.partial(_FileHandler, directory=str(rrd.parent))
    files = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=files.serve_forever, daemon=True).start()
    source = f"http://127.0.0.1:{files.server_address[1]}/{urllib.parse.quote(rrd.name)}"
    web, grpc = free_port(), free_port()
    env = {**os.environ, "CI": "1", "HOME": str(home)}  # no analytics file in the real HOME
    cmd = [rerun, "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web),
           "--port", str(grpc), *([] if proxy else [source])]
    grpc_url = f"rerun+http://127.0.0.1:{grpc}/proxy" if proxy else ""
    log.info("serving: %s", " ".join(cmd))
    # Its own process group: the ``rerun`` entry point starts the viewer binary as a child.
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        base = f"http://127.0.0.1:{web}"
        try:
            _wait_http(base + "/", 60.0)
        except RenderError:
            _stop(proc)
            err = proc.communicate(timeout=10)[1].decode(errors="replace")[-2000:]
            raise RenderError(f"rerun --serve-web failed: {err}") from None
        urls = [source, *([grpc_url] if proxy else [])]
        query = "&".join(f"url={urllib.parse.quote(u, safe='')}" for u in urls)
        yield f"{base}/?{query}&renderer=webgl", grpc_url
    finally:
        _stop(proc)
        files.shutdown()
        files.server_close()


class DevTools:
    """A minimal Chrome DevTools protocol client over ``--remote-debugging-pipe``."""

    def __init__(self, chromium: str, size: tuple[int, int], profile: Path) -> None:
        w, h = size
        read_chrome, write_ours = os.pipe()  # chrome reads commands from fd 3
        read_ours, write_chrome = os.pipe()  # and writes replies to fd 4
        args = ["--headless=new", "--no-sandbox", "--remote-debugging-pipe",
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--hide-scrollbars",
                "--no-first-run", "--no-default-browser-check", "--disable-extensions",
                f"--user-data-dir={profile}", f"--window-size={w},{h}", "about:blank"]
        # The shell moves the pipe ends to the descriptors Chromium expects (3 in, 4 out); bash,
        # since dash takes only one-digit descriptors (a process that loaded rerun has more).
        script = f'exec "$0" "$@" 3<&{read_chrome} 4>&{write_chrome}'
        self.proc = subprocess.Popen(["bash", "-c", script, chromium, *args],
                                     pass_fds=(read_chrome, write_chrome),
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                     start_new_session=True)
        os.close(read_chrome)
        os.close(write_chrome)
        self._out, self._in = os.fdopen(write_ours, "wb"), os.fdopen(read_ours, "rb")
        self._next, self._buffer = 0, b""
        self.session: str | None = None

    def call(self, method: str, params: dict[str, Any] | None = None,
             session: bool = True) -> dict[str, Any]:
        """Send one command and return its result (events in between are skipped)."""
        self._next += 1
        message: dict[str, Any] = {"id": self._next, "method": method, "params": params or {}}
        if session and self.session is not None:
            message["sessionId"] = self.session
        self._out.write(json.dumps(message).encode() + b"\0")
        self._out.flush()
        while True:
            reply = self._read()
            if reply.get("id") == self._next:
                if "error" in reply:
                    raise RenderError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def _read(self) -> dict[str, Any]:
        while b"\0" not in self._buffer:
            chunk = self._in.read1(1 << 16)
            if not chunk:
                raise RenderError("chromium closed the DevTools pipe")
            self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(raw)

    def open(self, url: str, size: tuple[int, int]) -> None:
        targets = self.call("Target.getTargets", session=False)["targetInfos"]
        page = next(t for t in targets if t["type"] == "page")
        self.session = self.call("Target.attachToTarget",
                                 {"targetId": page["targetId"], "flatten": True},
                                 session=False)["sessionId"]
        self.resize(size)
        self.call("Page.enable")
        self.call("Page.navigate", {"url": url})

    def resize(self, size: tuple[int, int]) -> None:
        w, h = size
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": w, "height": h, "deviceScaleFactor": 1, "mobile": False})

    def capture(self) -> bytes:
        """The page as PNG bytes."""
        return base64.b64decode(self.call("Page.captureScreenshot", {"format": "png"})["data"])

    def screenshot(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(self.capture())

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.call("Browser.close", session=False)
        for stream in (self._out, self._in):
            with contextlib.suppress(OSError):
                stream.close()
        _stop(self.proc)


def render(rrd: Path, out: Path, *, wait: float = 50.0, shots: int = 1, every: float = 10.0,
           size: tuple[int, int] = (1600, 1000), load_size: tuple[int, int] = (480, 300),
           timeout: float = 300.0, chromium: str | None = None,
           rerun: str | None = None) -> list[Path]:
    """Render ``rrd`` and write ``shots`` PNG screenshots; returns their paths.

    Raises
    ------
    ValueError
        On a missing recording or bad numbers.
    RenderError
        When Chromium or the rerun CLI is missing or fails.
    """
    rrd = Path(rrd)
    if rrd.suffix != ".rrd" or not rrd.is_file():
        raise ValueError(f"recording {str(rrd)!r} is not an existing .rrd file")
    if Path(out).suffix != ".png":
        raise ValueError(f"--out {str(out)!r} must end in '.png'")
    if wait < 0 or every < 0 or shots < 1 or min(size) < 200 or min(load_size) < 100:
        raise ValueError(f"wait={wait}, every={every}, shots={shots}, size={size}; expected "
                         "non-negative seconds, at least one shot and a size of 200 px or more")
    browser = find_chromium(chromium)
    if browser is None:
        raise RenderError("chromium not found: install it with `apt-get install -y chromium`")
    cli = find_rerun(rerun)
    if cli is None:
        raise RenderError("the rerun CLI was not found (install rerun-sdk in this environment)")
    out = Path(out)
    paths = [out] if shots == 1 else [out.with_name(f"{out.stem}-{k + 1}.png")
                                      for k in range(shots)]
    with tempfile.TemporaryDirectory(prefix="render-") as tmp:
        served = compact(rrd, cli, Path(tmp))
        with serve(served, cli, Path(tmp)) as (url, _):
            log.info("opening %s", url)
            _shoot(browser, url, size, load_size, wait, every, paths, Path(tmp) / "profile",
                   timeout=timeout)
    return paths


def render_tabs(rrd: Path, shots: dict[Path, Any], *, wait: float = 50.0,
                size: tuple[int, int] = (1600, 1000), load_size: tuple[int, int] = (480, 300),
                timeout: float = 300.0, settle: float = 12.0, chromium: str | None = None,
                rerun: str | None = None) -> list[Path]:
    """Load ``rrd`` once and take one screenshot per blueprint of ``shots`` (PNG path ->
    ``rerun.blueprint.Blueprint``, for example the default layout with another tab open).

    Each blueprint is sent to the viewer over the gRPC proxy of ``rerun --serve-web`` as the
    active blueprint of the recording's application, then the page is given ``settle`` seconds
    and captured. Raises as :func:`render`.
    """
    import rerun as rr
    from rerun.chunk import RrdReader

    rrd = Path(rrd)
    if rrd.suffix != ".rrd" or not rrd.is_file():
        raise ValueError(f"recording {str(rrd)!r} is not an existing .rrd file")
    if not shots or any(Path(p).suffix != ".png" for p in shots):
        raise ValueError(f"shots {list(map(str, shots))}: expected one or more '.png' paths")
    browser, cli = find_chromium(chromium), find_rerun(rerun)
    if browser is None or cli is None:
        raise RenderError("chromium or the rerun CLI was not found")
    [store] = RrdReader(rrd).recordings()
    with tempfile.TemporaryDirectory(prefix="render-") as tmp:
        served = compact(rrd, cli, Path(tmp))
        with serve(served, cli, Path(tmp), proxy=True) as (url, grpc):
            tools = DevTools(browser, size, Path(tmp) / "profile")
            stream = None
            try:
                tools.open(url, load_size)
                stream = rr.RecordingStream(store.application_id,
                                            recording_id=store.recording_id,
                                            send_properties=False)
                stream.connect_grpc(grpc)
                time.sleep(max(wait - SETTLE, 0.0))
                _until_still(tools, timeout)
                tools.resize(size)
                for path, blueprint in shots.items():
                    stream.send_blueprint(blueprint, make_active=True)
                    stream.flush()
                    time.sleep(settle)
                    _until_still(tools, timeout, poll=2.0, still=2)
                    tools.screenshot(Path(path))
                    log.info("wrote %s", path)
            finally:
                tools.close()
                if stream is not None:
                    stream.disconnect()
    return list(shots)


def compact(rrd: Path, rerun: str, tmp: Path) -> Path:
    """A copy of ``rrd`` with its chunks compacted (``rerun rrd optimize``), or ``rrd`` itself.

    Fewer, larger chunks load faster in the web viewer; the data are the same.
    """
    out = tmp / rrd.name
    env = {**os.environ, "CI": "1", "HOME": str(tmp)}
    res = subprocess.run([rerun, "rrd", "optimize", str(rrd), "-o", str(out)], env=env,
                         capture_output=True, timeout=600, check=False)
    if res.returncode != 0 or not out.is_file():
        log.warning("rerun rrd optimize failed; serving the file as it is")
        return rrd.resolve()
    return out


def _until_still(tools: DevTools, timeout: float, poll: float = 5.0, still: int = 3) -> None:
    """Wait (at most ``timeout`` s) until ``still`` screenshots ``poll`` s apart are identical:
    the recording has finished loading (the cursor follows the end, so nothing moves)."""
    deadline, last, same = time.monotonic() + timeout, b"", 0
    while time.monotonic() < deadline:
        shot = tools.capture()
        same = same + 1 if shot == last else 0
        if same >= still:
            return
        last = shot
        time.sleep(poll)
    log.warning("the viewer was still changing after %.0f s more; taking the screenshots", timeout)


def _shoot(browser: str, url: str, size: tuple[int, int], load_size: tuple[int, int],
           wait: float, every: float, paths: list[Path], profile: Path,
           timeout: float = 300.0) -> None:
    """Load ``url`` in a small window (software rendering costs per pixel), then enlarge it
    and take the screenshots."""
    tools = DevTools(browser, size, profile)
    try:
        tools.open(url, load_size)
        time.sleep(max(wait - SETTLE, 0.0))
        _until_still(tools, timeout)
        tools.resize(size)
        time.sleep(min(wait, SETTLE))
        for k, path in enumerate(paths):
            if k:
                time.sleep(every)
            tools.screenshot(path)
            log.info("wrote %s", path)
    finally:
        tools.close()


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r}; expected WIDTHxHEIGHT") from None
    return w, h


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recording", type=Path, help="the .rrd file to render")
    parser.add_argument("--out", type=Path, required=True, help="screenshot path (.png)")
    parser.add_argument("--wait", type=float, default=50.0,
                        help="seconds to wait at least before the first screenshot (default 50)")
    parser.add_argument("--timeout", type=float, default=300.0,
                        help="after --wait, seconds to wait at most for the viewer to finish "
                        "loading (it has when the page stops changing; default 300)")
    parser.add_argument("--shots", type=int, default=1, help="number of screenshots")
    parser.add_argument("--every", type=float, default=10.0, help="seconds between shots")
    parser.add_argument("--size", type=_size, default=(1600, 1000), help="WIDTHxHEIGHT")
    parser.add_argument("--load-size", type=_size, default=(480, 300),
                        help="window size while the recording loads (smaller loads faster)")
    parser.add_argument("--chromium", help="Chromium executable (default: chromium on PATH)")
    parser.add_argument("--rerun", help="rerun CLI (default: the one beside this Python)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        render(args.recording, args.out, wait=args.wait, shots=args.shots, every=args.every,
               timeout=args.timeout,
               size=args.size, load_size=args.load_size, chromium=args.chromium,
               rerun=args.rerun)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except RenderError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_TOOL
    return 0


if __name__ == "__main__":
    sys.exit(main())
