"""The ROS tests' harness: a wire round trip of messages, and a real ``roscore`` on a free port.

Every process a test starts runs in its own process group and is stopped by that group's id, even
when the test fails. Without rospy the tests skip; without ``roscore`` the ones that need a master do.
"""

from __future__ import annotations

import io
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

NO_ROSPY = "ROS 1 (rospy and its message packages) is not installed: apt-get install ros-core python3-rospy ... (README)"

REPO = Path(__file__).resolve().parents[2]


def wire(msg: Any, cls: Any = None) -> Any:
    """``msg`` serialised and read back, as a subscriber receives it."""
    buff = io.BytesIO()
    msg.serialize(buff)
    out = (cls or type(msg))()
    out.deserialize(buff.getvalue())
    return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def alcon_command() -> list[str]:
    """How to run ``alcon ros`` / ``alcon ros-sim``: the installed package's own CLI."""
    return [sys.executable, "-m", "alcon"]


class Proc:
    """A child process in its own process group, its output collected line by line."""

    def __init__(self, args: list[str], env: dict[str, str]):
        self.args = args
        self.popen = subprocess.Popen(args, env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                      start_new_session=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            self.lines.append(line.rstrip("\n"))

    @property
    def alive(self) -> bool:
        return self.popen.poll() is None

    def wait_for(self, text: str, timeout_s: float = 20.0, since: int = 0) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in self.lines[since:]:
                if text in line:
                    return line
            if not self.alive and not self._reader.is_alive():
                break
            time.sleep(0.02)
        raise AssertionError(f"{' '.join(self.args[:4])}: no line with {text!r} in {timeout_s} s; output:\n" + "\n".join(self.lines))

    def finish(self, timeout_s: float = 60.0) -> int:
        try:
            return self.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.stop()
            raise AssertionError(f"{' '.join(self.args[:4])} ran past {timeout_s} s; output:\n" + "\n".join(self.lines)) from None

    def stop(self) -> None:
        """SIGINT to the group, then SIGKILL; waits for the process."""
        if self.popen.poll() is None:
            for sig, wait_s in ((signal.SIGINT, 5.0), (signal.SIGKILL, 5.0)):
                try:
                    os.killpg(self.popen.pid, sig)
                except ProcessLookupError:
                    break
                try:
                    self.popen.wait(wait_s)
                    break
                except subprocess.TimeoutExpired:
                    continue
        else:
            try:  # children left behind in the group (roscore's rosmaster and rosout)
                os.killpg(self.popen.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        self._reader.join(2.0)


class Ros:
    """A ``roscore`` on a free loopback port, and the processes a test runs against it."""

    def __init__(self, tmp: Path):
        self.port = free_port()
        self.uri = f"http://127.0.0.1:{self.port}"
        home = tmp / "ros_home"
        (home / "log").mkdir(parents=True, exist_ok=True)
        self.env = {**os.environ, "ROS_MASTER_URI": self.uri, "ROS_HOSTNAME": "127.0.0.1", "ROS_HOME": str(home),
                    "ROS_LOG_DIR": str(home / "log"), "PYTHONUNBUFFERED": "1", "HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1"}
        self.env.pop("ROS_IP", None)
        self.env.pop("ROS_NAMESPACE", None)
        self.procs: list[Proc] = []
        self.core: Proc | None = None

    def start_core(self, timeout_s: float = 20.0) -> None:
        import rosgraph

        self.core = self.run(["roscore", "-p", str(self.port)])
        deadline = time.monotonic() + timeout_s
        while not rosgraph.is_master_online(self.uri):
            if time.monotonic() > deadline or not self.core.alive:
                raise AssertionError("roscore did not come up; output:\n" + "\n".join(self.core.lines))
            time.sleep(0.1)

    def stop_core(self) -> None:
        assert self.core is not None
        self.core.stop()
        self.procs.remove(self.core)
        self.core = None

    def run(self, args: list[str], ns: str | None = None) -> Proc:
        env = dict(self.env)
        if ns is not None:
            env["ROS_NAMESPACE"] = ns
        proc = Proc(args, env)
        self.procs.append(proc)
        return proc

    def node(self, *ros_args: str, ns: str | None = None) -> Proc:
        """``alcon ros`` with ROS arguments, started; returns when it is up."""
        proc = self.run([*alcon_command(), "ros", *ros_args], ns)
        proc.wait_for("alcon ros: planner", timeout_s=30.0)
        return proc

    def stop_all(self) -> None:
        for proc in reversed(self.procs):
            proc.stop()
        self.procs.clear()
