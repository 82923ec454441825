"""Lifecycle ``change_state`` requests of the driver: every one answered (no rclpy import).

rclpy's own ``change_state`` service raises ``RCLError`` out of the executor for a transition
that is not available from the current state (or an unknown id or label), which would stop the
driver's spin with current possibly flowing. :func:`answer_every_request` puts a gate in front
of it: an available transition runs as before, any other request is refused (``success``
false) and the reason logged, and a transition that fails is answered too.
"""

from __future__ import annotations

from typing import Any

from lifecycle_msgs.srv import ChangeState


def answer_every_request(node: Any) -> None:
    """Put the gate in front of ``node``'s ``change_state`` service (an rclpy
    ``LifecycleNode``'s): rclpy's callback runs only for a transition available from the
    current state (matched by label, else by id)."""
    change_state = node._service_change_state.callback

    def on_change_state(request: ChangeState.Request, response: ChangeState.Response
                        ) -> ChangeState.Response:
        t = request.transition
        machine = node._state_machine
        available = {(tid, label) for tid, label, *_ in machine.available_transitions}
        match = [tid for tid, label in available
                 if (t.label and label == t.label) or (not t.label and tid == t.id)]
        state = machine.current_state[1]
        if not match:
            names = sorted(f'{label} ({tid})' for tid, label in available)
            node.get_logger().warning(
                f'lifecycle request refused: transition {t.label or t.id!r} is not available '
                f'in state {state!r} (available: {", ".join(names)})',
                throttle_duration_sec=1.0)
            response.success = False
            return response
        request.transition.id, request.transition.label = match[0], ''
        try:
            return change_state(request, response)
        except Exception as exc:   # noqa: BLE001 - a request must never stop the driver
            node.get_logger().error(f'lifecycle request {t.id!r} in state {state!r} failed: '
                                    f'{exc}')
            response.success = False
            return response

    node._service_change_state.callback = on_change_state
