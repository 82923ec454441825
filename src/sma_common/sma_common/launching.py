"""What starting a node graph needs, whoever starts it: where ``ros2 run`` finds an executable,
and a ROS domain id of the graph's own.

The sim runner (:mod:`sma_bringup.runner`) and the graph-test harness
(:mod:`sma_common.testing.graph`) both start nodes through these, so they find the same files
and their domain claims (one lock file per id in :data:`LOCK_DIR`) never collide.

No rclpy import here; ``ament_index_python`` is imported when an executable is looked up.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from typing import IO, Sequence

__all__ = ['LOCK_DIR', 'LaunchError', 'claim_domain_id', 'executable_path']

#: One lock file per claimed domain id, shared by every run on this machine.
LOCK_DIR = Path('/tmp/sma_ros_domains')


class LaunchError(RuntimeError):
    """A node process could not be started, or did not become ready."""


def executable_path(package: str, executable: str) -> Path:
    """Where ``ros2 run package executable`` finds the file: <prefix>/lib/<package>/<exe>.

    Raises
    ------
    LaunchError
        If the package is not in the ament index or has no such executable.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise LaunchError(f'package {package!r} not found in the ament index '
                          f'(AMENT_PREFIX_PATH={os.environ.get("AMENT_PREFIX_PATH", "")!r}): '
                          f'source install/setup.bash') from None
    path = Path(prefix) / 'lib' / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise LaunchError(f'package {package!r} has no executable {executable!r} at '
                          f'{str(path)!r}')
    return path


def claim_domain_id(candidates: Sequence[int]) -> tuple[int, IO[str]]:
    """Claim the first of ``candidates`` no other run on this machine holds (a lock file per id).

    Returns the id and the open lock file; the claim lasts until the file is closed.

    Raises
    ------
    LaunchError
        If every candidate is held.
    """
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    for domain in candidates:
        handle = open(LOCK_DIR / f'{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise LaunchError(f'no free ROS domain id in {list(candidates)!r}; set ROS_DOMAIN_ID')
