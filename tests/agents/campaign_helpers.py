"""Helpers of the campaign tests (a uniquely named module, importable from every test file here): optional
packages that CI must have, and a real Ray head node started in a private temporary folder."""

from __future__ import annotations

import importlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import pytest

REPO = Path(__file__).resolve().parents[2]


def require(module: str) -> ModuleType:
    """Import an optional package a test needs: skip without it, but fail under CI (``CI`` set), where the
    test extras and the cluster extra are installed and a skip would hide a regression."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if os.environ.get("CI"):
            pytest.fail(f"optional package {module!r} is not installed ({exc}); CI is set, so this test may not "
                        f"be skipped: pip install -e '.[test,cluster]'")
        pytest.skip(f"optional package {module!r} is not installed")


@dataclass
class RayHead:
    """A ``ray start --head --block`` process of this test session: its GCS address, and the environment in
    which a plain ``ray.init()`` finds it (``RAY_TMPDIR``: its own folder, so no other Ray user on the machine
    sees it, and it sees none of theirs)."""

    address: str
    env: dict[str, str]
    temp_dir: Path
    process: subprocess.Popen


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _our_ray_processes(temp_dir: Path) -> list[int]:
    """Processes whose command line names ``temp_dir``: the ones the head started (raylet, GCS, workers)."""
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            if str(temp_dir).encode() in (proc / "cmdline").read_bytes():
                pids.append(int(proc.name))
        except OSError:
            continue
    return pids


def stop_ray_head(head: RayHead, grace_s: float = 1.0) -> None:
    """Stop the head's process group (SIGTERM, then SIGKILL after ``grace_s``: Ray would drain for 30 s), then
    any process still running from its folder, by id; remove the folder. Never ``ray stop``, which stops every
    Ray on the host."""
    try:
        os.killpg(head.process.pid, signal.SIGTERM)
        head.process.wait(grace_s)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        pass
    try:
        os.killpg(head.process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    head.process.wait(30)
    for pid in _our_ray_processes(head.temp_dir):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    shutil.rmtree(head.temp_dir, ignore_errors=True)


def start_ray_head(num_cpus: int, timeout_s: float = 240.0) -> RayHead:
    """Start a Ray head node with ``num_cpus`` CPUs; fail (after cleaning up) if it is not up in ``timeout_s``."""
    require("ray")
    # short: Ray's unix socket paths under it must stay within 107 characters
    temp_dir = Path(tempfile.mkdtemp(prefix="tmr", dir="/tmp"))
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    env.update(RAY_TMPDIR=str(temp_dir), RAY_USAGE_STATS_ENABLED="0")
    ray_cli = Path(sys.executable).with_name("ray")
    log = open(temp_dir / "head.log", "wb")
    proc = subprocess.Popen([str(ray_cli), "start", "--head", "--block", f"--num-cpus={num_cpus}",
                             f"--port={_free_port()}", "--include-dashboard=false", "--disable-usage-stats"],
                            env=env, cwd=REPO, start_new_session=True, stdout=log, stderr=subprocess.STDOUT)
    log.close()
    head = RayHead("", env, temp_dir, proc)
    address_file = temp_dir / "ray" / "ray_current_cluster"  # written by `ray start` once the node is up
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        if address_file.is_file() and address_file.read_text().strip():
            head.address = address_file.read_text().strip()
            return head
        time.sleep(0.2)
    text = (temp_dir / "head.log").read_text(errors="replace")[-3000:]
    stop_ray_head(head)
    pytest.fail(f"ray start --head did not come up within {timeout_s:.0f} s (exit {proc.poll()}):\n{text}")
