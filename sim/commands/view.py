"""``rmipp view PATH.rrd``: open a recording in the rerun viewer, or say how to view it.

Where a display exists the native viewer is started on the file. On a headless machine nothing
is started; the command prints the exact command that serves rerun's web viewer bound to the
loopback address (127.0.0.1), to be opened from a browser on the same machine or through an SSH
tunnel.
"""

from __future__ import annotations

import argparse
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

__all__ = [
    "HELP",
    "NAME",
    "add_arguments",
    "has_display",
    "rerun_executable",
    "run",
    "verify_recording",
]

NAME = "view"
HELP = "open a .rrd recording in the rerun viewer (or print how to on a headless machine)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", type=Path, help="a .rrd file written by `rmipp run`")
    parser.add_argument(
        "--web", action="store_true", help="serve the web viewer on 127.0.0.1 instead"
    )
    parser.add_argument(
        "--print-only", action="store_true", help="only print the command, start nothing"
    )


def has_display(environ: os._Environ[str] | dict[str, str] | None = None) -> bool:
    """True when a native window can open (X11 or Wayland on Linux; always on macOS/Windows)."""
    env = os.environ if environ is None else environ
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def rerun_executable() -> str:
    """The ``rerun`` CLI of the installed rerun-sdk (next to this interpreter, else on PATH)."""
    beside = Path(sys.executable).parent / "rerun"
    if beside.exists():
        return str(beside)
    found = shutil.which("rerun")
    if found is None:
        raise FileNotFoundError("the `rerun` command of rerun-sdk is not installed")
    return found


def web_command(recording: Path) -> list[str]:
    """The command that serves ``recording`` in rerun's web viewer on the loopback address."""
    return [
        rerun_executable(),
        "--web-viewer",
        "--bind",
        "127.0.0.1",
        "--web-viewer-port",
        "9090",
        str(recording),
    ]


def verify_recording(recording: Path) -> None:
    """Raise ValueError unless ``recording`` is a complete rerun recording.

    The file is opened with :class:`rerun.chunk.RrdReader`: a random file fails on its header, a
    truncated one on its last message or on its missing footer (a complete recording of this
    rerun version ends with one), and a file with no recording store is refused too.
    """
    import warnings

    import rerun as rr

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "no footer/manifest": the writer never closed it
        try:
            stores = rr.chunk.RrdReader(recording).recordings()
        except Warning as exc:
            raise ValueError(
                f"{recording}: incomplete recording ({exc}); was the run interrupted?"
            ) from None
        except (RuntimeError, ValueError, OSError) as exc:
            raise ValueError(f"{recording}: not a readable rerun recording: {exc}") from None
    if not stores:
        raise ValueError(f"{recording}: the file holds no recording")


def run(args: argparse.Namespace) -> int:
    recording: Path = args.recording
    if not recording.is_file():
        raise FileNotFoundError(f"no recording at {recording}")
    if recording.suffix != ".rrd":
        raise ValueError(f"{recording}: expected a .rrd recording")
    verify_recording(recording)
    if args.web or not has_display():
        cmd = web_command(recording)
        if args.print_only or not args.web:
            print("No display found. Serve the recording in rerun's web viewer with:")
            print(f"  {shlex.join(cmd)}")
            print("then open http://127.0.0.1:9090 in a browser on this machine")
            print("(from another machine: ssh -L 9090:127.0.0.1:9090 -L 9876:127.0.0.1:9876 HOST).")
            return 0
        return subprocess.call(cmd)
    cmd = [rerun_executable(), str(recording)]
    if args.print_only:
        print(shlex.join(cmd))
        return 0
    return subprocess.call(cmd)
