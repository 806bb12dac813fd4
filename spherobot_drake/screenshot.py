"""Headless-Chromium screenshots of an HTML replay, and the command that makes the README's
animation figure.

``python -m spherobot_drake.screenshot --duration 15 --screenshot diagrams/figures/animation.png``
writes the figure (:func:`main`; ``python -m spherobot_drake.visualization`` still runs it).
Chromium runs with no network: every host resolves to nothing and the proxy is a closed local
port.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import pathlib
import shutil
import signal
import subprocess
import tempfile
from collections.abc import Sequence

__all__ = ["find_chromium", "screenshot_html", "main"]


def find_chromium() -> str | None:
    """Path of a Chromium (or Chrome) executable, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        found = shutil.which(name)
        if found:
            return found
    return "/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None


def screenshot_html(html: pathlib.Path, png: pathlib.Path, *, width: int = 800,
                    height: int = 600, virtual_time_ms: int = 4000, chromium: str | None = None,
                    timeout: float = 45.0, attempts: int = 2) -> pathlib.Path:
    """Render an HTML file with headless Chromium (no network: every host resolves to
    nothing and the proxy is a closed local port) and save a ``width`` × ``height`` px PNG.

    WebGL runs on SwiftShader (CPU). ``virtual_time_ms`` is the page's virtual-time budget
    [ms]: how far the animation has played when the picture is taken. Headless Chromium
    occasionally never returns; after ``timeout`` [s] its process group is killed and it is
    tried again, up to ``attempts`` times.

    Raises:
        FileNotFoundError: no Chromium (``chromium`` not on PATH).
        RuntimeError: Chromium failed, timed out or wrote no PNG (with its stderr tail).
    """
    chromium = chromium or find_chromium()
    if chromium is None:
        raise FileNotFoundError("no Chromium found (install Debian's 'chromium' package)")
    html, png = pathlib.Path(html).resolve(), pathlib.Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    failure = ""
    for _ in range(max(1, attempts)):
        with tempfile.TemporaryDirectory(prefix="spherobot_chromium_") as profile:
            target = pathlib.Path(profile) / "shot.png"
            command = [
                chromium, "--headless", "--no-sandbox", "--disable-gpu",
                "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-quic",
                "--no-first-run", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--disable-extensions",
                "--disable-default-apps", "--hide-scrollbars",
                "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9",
                f"--user-data-dir={profile}", f"--screenshot={target}",
                f"--window-size={width},{height}", f"--virtual-time-budget={virtual_time_ms}",
                html.as_uri(),
            ]
            returncode, stderr = _run_process_group(command, timeout)
            if returncode == 0 and target.exists():
                shutil.move(str(target), png)
                return png
            tail = "\n".join(stderr.strip().splitlines()[-10:])
            failure = (f"timed out after {timeout} s" if returncode is None
                       else f"exited with {returncode}") + \
                f" and {'a' if target.exists() else 'no'} screenshot:\n{tail}"
    raise RuntimeError(f"chromium {failure}")


def _run_process_group(command: list[str], timeout: float) -> tuple[int | None, str]:
    """Run ``command`` in its own process group; on timeout kill that group (Chromium's
    helper processes too). Returns (exit code or None on timeout, stderr)."""
    process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _, stderr = process.communicate(timeout=timeout)
        return process.returncode, stderr
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        _, stderr = process.communicate()
        return None, stderr


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m spherobot_drake.screenshot [--scenario circle] [--duration S]
    [--html FILE] [--screenshot PNG]``: write an HTML replay and optionally its screenshot
    (the README figure is made with ``--duration 15 --screenshot
    diagrams/figures/animation.png``)."""
    from .visualization import animate

    parser = argparse.ArgumentParser(prog="python -m spherobot_drake.screenshot",
                                     description=main.__doc__)
    parser.add_argument("--scenario", default="circle")
    parser.add_argument("--duration", type=float, default=8.0, help="simulated time [s]")
    parser.add_argument("--html", type=pathlib.Path, help="HTML replay (default: temporary)")
    parser.add_argument("--screenshot", type=pathlib.Path,
                        help="PNG of the final state (the HTML then does not autoplay)")
    parser.add_argument("--width", type=int, default=1000)
    parser.add_argument("--height", type=int, default=700)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        html = args.html or pathlib.Path(folder) / "animation.html"
        # Playing the replay headless costs real time per frame, so the picture is of the
        # final state, shown without playing.
        animate(args.scenario, duration=args.duration, html=html,
                autoplay=args.screenshot is None)
        if args.screenshot is not None:
            screenshot_html(html, args.screenshot, width=args.width, height=args.height,
                            virtual_time_ms=2000)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
