"""Real-time settings of a node process: heap freeze, SCHED_FIFO priority, GIL switch interval.

No ROS import: the driver's configuration checks ``thread_priority`` with
:func:`check_thread_priority` without rclpy.
"""

from __future__ import annotations

import gc
import os
import sys
from typing import Any

__all__ = ['THREAD_PRIORITY_RANGE', 'SWITCH_INTERVAL', 'check_thread_priority', 'freeze_heap',
           'set_thread_priority']

#: Range of a node's ``thread_priority`` parameter (0: the normal scheduler).
THREAD_PRIORITY_RANGE = (0, 99)
#: [s] sys.setswitchinterval under SCHED_FIFO (Python's default is 5 ms).
SWITCH_INTERVAL = 2.0e-4


def freeze_heap() -> int:
    """Collect once, then move every object alive now out of the collector's reach.

    Called when a node has finished starting: the imported modules, the robot description and
    the preallocated messages (tens of thousands of objects) are then never traversed again,
    so a full collection during a callback costs what the few objects made since cost, not
    milliseconds. Returns the number of frozen objects.
    """
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def check_thread_priority(priority: Any) -> int:
    """``priority`` if it is an integer in :data:`THREAD_PRIORITY_RANGE`, else ValueError."""
    lo, hi = THREAD_PRIORITY_RANGE
    if isinstance(priority, bool) or not isinstance(priority, int) or not lo <= priority <= hi:
        raise ValueError(f'thread_priority must be an integer in [{lo}, {hi}], got {priority!r}')
    return priority


def set_thread_priority(priority: int, logger: Any = None) -> str:
    """Run every thread of this process under SCHED_FIFO at ``priority`` (1-99).

    As ros2_control's controller_manager does with its ``thread_priority``: on a machine whose
    cores are shared, the 1 kHz loop then holds (README, "Measured figures"). Threads started
    later inherit the policy from the thread that starts them. 0 leaves the scheduling alone.
    Linux only; needs CAP_SYS_NICE or an ``rtprio`` limit (``/etc/security/limits.conf``).
    With a ``logger`` (an rclpy node's), the outcome is logged: INFO when applied, WARN why not.

    Returns
    -------
    str
        '' when applied (or 0), else why not -- the process keeps the normal scheduler.

    Raises
    ------
    ValueError
        If ``priority`` is not an integer in :data:`THREAD_PRIORITY_RANGE`.
    """
    if check_thread_priority(priority) == 0:
        return ''
    if not hasattr(os, 'sched_setscheduler'):
        why = 'thread_priority: SCHED_FIFO is not available on this system'
        if logger is not None:
            logger.warning(why)
        return why
    param = os.sched_param(priority)
    try:
        tids = sorted(int(t) for t in os.listdir('/proc/self/task'))
    except OSError:
        tids = [0]
    for tid in tids:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
        except ProcessLookupError:
            continue                                   # a thread that has just ended
        except OSError as exc:
            why = (f'SCHED_FIFO priority {priority} not permitted ({exc.strerror}): needs '
                   f'CAP_SYS_NICE or an rtprio limit; running with the normal scheduler')
            if logger is not None:
                logger.warning(why)
            return why
    # a thread waiting for the GIL asks the holder to drop it after this interval: at the
    # default 5 ms a 1 kHz tick could wait for the sim physics thread several periods
    sys.setswitchinterval(SWITCH_INTERVAL)
    if logger is not None:
        logger.info(f'thread_priority {priority}: {len(tids)} thread(s) under SCHED_FIFO, GIL '
                    f'switch interval {SWITCH_INTERVAL * 1e3:g} ms')
    return ''
