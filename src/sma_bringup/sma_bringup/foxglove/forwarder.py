"""The bridge's forwarding thread: raw subscriptions in one wait set, bytes to the channels.

The hot path of :mod:`.bridge_node`: each serialised message goes, untouched and with the
middleware's receive time, to its channel's log function. No rclpy here: the node passes in
the function that builds the wait set (:class:`sma_bag.ros.RawWaitSet` on its context).
"""

from __future__ import annotations

import threading
from typing import Any, Callable

from foxglove import Channel

#: Messages taken per subscription per wake-up, and the depth of each raw subscription.
TAKE_DEPTH = 100
WAIT_TIMEOUT = 0.05            # s, longest wait of the forwarding thread (reaction to changes)


class Forwarder:
    """The forwarding thread: raw subscriptions in one wait set, bytes to the channels.

    The executor's thread creates the subscriptions and calls :meth:`replace` with the new
    set; this thread picks it up within :data:`WAIT_TIMEOUT`, and destroys subscriptions that
    are no longer forwarded (it is the only thread that waits on them).

    Parameters
    ----------
    wait_set : callable
        Builds a wait set on a list of raw subscriptions; its ``wait(timeout_s)`` returns
        those with messages ready.
    """

    def __init__(self, wait_set: Callable[[list[Any]], Any]) -> None:
        self._wait_set = wait_set
        self._lock = threading.Lock()
        self._routes: dict[Any, Callable[[bytes, int], None]] = {}
        self._retired: list[Any] = []
        self._version = 0
        self._changed = threading.Event()
        self._stop = threading.Event()
        self.forwarded = 0
        self._thread = threading.Thread(target=self._run, name='foxglove-forward', daemon=True)
        self._thread.start()

    def replace(self, routes: dict[Any, Callable[[bytes, int], None]],
                retired: list[Any]) -> None:
        """Forward ``routes`` (subscription -> log function) from now on; destroy ``retired``."""
        with self._lock:
            self._routes = dict(routes)
            self._retired += retired
            self._version += 1
        self._changed.set()

    def _run(self) -> None:
        version = -1
        routes: dict[Any, Callable[[bytes, int], None]] = {}
        wait_set: Any = None
        while not self._stop.is_set():
            if self._version != version:
                self._changed.clear()
                with self._lock:
                    version, routes, retired = self._version, self._routes, self._retired
                    self._retired = []
                wait_set = self._wait_set(list(routes)) if routes else None
                for sub in retired:
                    sub.destroy()
            if wait_set is None:                 # nothing forwarded: sleep until a change
                self._changed.wait(1.0)
                continue
            for sub in wait_set.wait(WAIT_TIMEOUT):
                log = routes[sub]
                for _ in range(TAKE_DEPTH):
                    item = sub.handle.take_message(sub.msg_type, True)
                    if item is None:
                        break
                    data, info = item
                    log(data, info.get('received_timestamp') or 0)
                    self.forwarded += 1

    def close(self) -> None:
        """Stop the thread and destroy every subscription it held."""
        self._stop.set()
        self._changed.set()
        self._thread.join(timeout=5.0)
        with self._lock:
            subs = list(self._routes) + self._retired
            self._routes, self._retired = {}, []
        for sub in subs:
            sub.destroy()


def log_function(channel: Channel) -> Callable[[bytes, int], None]:
    """The route of ``channel``: log a message's bytes with its receive time [ns] (0: unknown,
    the SDK stamps it)."""
    base_log = channel.base.log

    def log(data: bytes, received_ns: int) -> None:
        base_log(data, received_ns or None)
    return log
