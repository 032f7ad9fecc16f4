"""Child processes of ``hil-bench run`` and ``soak``: start, watch, explain a crash, stop all.

Each node runs as ``python -m hil_bench NODE ...`` with its stdout in ``<name>.log`` and its
stderr in ``<name>.stderr`` of the run folder, so that when a node dies the supervisor can
name it and show *its* error (the traceback's last lines), not the timeout of the node that
was waiting for it. A failure stops every other node within :data:`FAIL_STOP_S` (SIGINT, then
SIGKILL); no child outlives its supervisor.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

#: After a failure, the others get this long to exit on SIGINT before they are killed.
FAIL_STOP_S = 0.5
#: On a normal stop (Ctrl-C, end of a soak) they get longer, to write their outputs.
STOP_GRACE_S = 3.0
#: Lines of a crashed node's stderr shown to the user.
TAIL_LINES = 6


class NodeProcessError(RuntimeError):
    """A node process exited unexpectedly; the message names it and quotes its error."""


@dataclass
class NodeProcess:
    """One node child process with its own log files in ``log_dir``."""

    name: str
    cmd: list[str]
    log_dir: Path
    popen: subprocess.Popen[bytes] | None = field(default=None, repr=False)

    @property
    def stdout_path(self) -> Path:
        return self.log_dir / f"{self.name}.log"

    @property
    def stderr_path(self) -> Path:
        return self.log_dir / f"{self.name}.stderr"

    def start(self, extra: tuple[str, ...] = ()) -> None:
        """Start (or restart) the node; its logs are appended to, so a restart keeps both."""
        with self.stdout_path.open("ab") as out, self.stderr_path.open("ab") as err:
            self.popen = subprocess.Popen(
                [*self.cmd, *extra],
                stdout=out,
                stderr=err,
                env=os.environ | {"PYTHONUNBUFFERED": "1"},
            )

    def poll(self) -> int | None:
        return None if self.popen is None else self.popen.poll()

    @property
    def running(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def kill(self) -> None:
        """SIGKILL and reap (a crash, as the ``process_restart`` fault wants)."""
        if self.popen is not None:
            self.popen.kill()
            self.popen.wait()

    def stderr_tail(self, lines: int = TAIL_LINES) -> list[str]:
        try:
            text = self.stderr_path.read_text(errors="replace")
        except OSError:
            return []
        return [line for line in text.splitlines() if line.strip()][-lines:]

    def failure(self, code: int) -> NodeProcessError:
        """The error to report for this node's exit with ``code``: what, where, the log file."""
        if code < 0:
            how = f"was killed by {signal.Signals(-code).name}"
        else:
            how = f"exited with code {code}"
        tail = self.stderr_tail()
        headline = f"{self.name} {how}" + (f": {tail[-1].strip()}" if tail else "")
        where = _innermost_frame(tail)
        if where:
            headline += f" ({where})"
        body = "".join(f"\n  | {line}" for line in tail)
        return NodeProcessError(f"{headline}\n  stderr of {self.name}: {self.stderr_path}{body}")


def _innermost_frame(lines: list[str]) -> str:
    """``file:line`` of the innermost frame of a Python traceback in ``lines`` (or '')."""
    for line in reversed(lines):
        text = line.strip()
        if text.startswith('File "'):
            path, _, rest = text[6:].partition('", line ')
            return f"{path}:{rest.split(',')[0]}"
    return ""


def stop_all(procs: list[NodeProcess], grace_s: float) -> None:
    """SIGINT every running node, wait up to ``grace_s`` for all, SIGKILL what is left."""
    running = [p for p in procs if p.running]
    for p in running:
        assert p.popen is not None
        p.popen.send_signal(signal.SIGINT)
    deadline = time.monotonic() + grace_s
    for p in running:
        assert p.popen is not None
        try:
            p.popen.wait(max(deadline - time.monotonic(), 0.01))
        except subprocess.TimeoutExpired:
            p.popen.kill()
            p.popen.wait()
