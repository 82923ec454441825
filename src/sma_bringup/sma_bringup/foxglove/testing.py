"""Running the npm Foxglove WebSocket client (``test/foxglove_client/client.js``) (pure).

Used by the bridge's graph tests and its benchmark: the client is the Foxglove app's protocol
library, not ours, so what it receives is what the app would receive.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any, Mapping

__all__ = ['ClientRun', 'client_missing', 'hex_bytes', 'missing_in_span']


def client_missing(folder: Path) -> str:
    """Why the client cannot run (``''`` when it can): no node, or its packages missing."""
    if shutil.which('node') is None:
        return 'node is not installed (the Foxglove client tests need node >= 18 and npm)'
    if not (folder / 'node_modules' / '@foxglove' / 'ws-protocol').is_dir():
        return (f'the npm packages of {str(folder)!r} are not installed: run make setup '
                f'(npm ci in that folder)')
    return ''


class ClientRun:
    """One run of the client with a plan (see the script's header for the plan's keys)."""

    def __init__(self, folder: Path, plan: Mapping[str, Any], workdir: Path,
                 name: str = 'client') -> None:
        self.plan_path = workdir / f'{name}.plan.json'
        self.plan_path.write_text(json.dumps(plan))
        self.stderr_path = workdir / f'{name}.stderr'
        # the result goes to a file: a pipe nobody reads while the client runs would hold
        # its exit (it exits once the result is written)
        self.stdout_path = workdir / f'{name}.json'
        self._stderr = open(self.stderr_path, 'w')
        self._stdout = open(self.stdout_path, 'w')
        self.proc = subprocess.Popen(['node', str(folder / 'client.js'), str(self.plan_path)],
                                     stdout=self._stdout, stderr=self._stderr,
                                     stdin=subprocess.DEVNULL)

    def result(self, timeout: float) -> dict[str, Any]:
        """Wait for the client (at most ``timeout`` [s]) and return its JSON result.

        Raises
        ------
        AssertionError
            When it does not finish, or prints no JSON (the message holds its stderr).
        """
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f'the Foxglove client did not finish within {timeout:g} s; '
                                 f'stderr: {self._read_stderr()}') from None
        self._stderr.close()
        self._stdout.close()
        out = self.stdout_path.read_text()
        try:
            return json.loads(out)
        except ValueError:
            raise AssertionError(f'the Foxglove client printed no JSON (exit '
                                 f'{self.proc.returncode}): {out[:2000]!r}; stderr: '
                                 f'{self._read_stderr()}') from None

    def _read_stderr(self) -> str:
        self._stderr.flush()
        return self.stderr_path.read_text(errors='replace')[-4000:]


def hex_bytes(data: bytes) -> str:
    """The hex text the client reports a message's bytes as."""
    return bytes(data).hex()


def missing_in_span(received_hex: list[str], reference: list[bytes]) -> tuple[int, int, int]:
    """Messages a client lost, judged against a reference subscriber of the same topic.

    Parameters
    ----------
    received_hex : list of str
        The client's messages, as hex, in arrival order.
    reference : list of bytes
        The same topic's messages as a direct subscriber got them, in order.

    Returns
    -------
    tuple of int
        ``(missing, span, foreign)``: of the reference messages from the first to the last one
        the client got (``span`` of them), how many it did not get; and how many of the
        client's messages the reference never saw.
    """
    ref_hex = [bytes(b).hex() for b in reference]
    index = {h: i for i, h in enumerate(ref_hex)}
    positions = [index[h] for h in received_hex if h in index]
    foreign = len(received_hex) - len(positions)
    if not positions:
        return 0, 0, foreign
    got = set(received_hex)
    span = ref_hex[min(positions):max(positions) + 1]
    return sum(1 for h in span if h not in got), len(span), foreign
