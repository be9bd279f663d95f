"""Managed (lifecycle) nodes: what the plant and the controller share (imports rclpy lazily).

Both loop nodes are ``rclpy.lifecycle.LifecycleNode`` s (the standard ROS 2
state machine: unconfigured, inactive, active, finalized; ``ros2 lifecycle
get/set``, the ``<node>/change_state`` service), as ros2_control's
controllers are.  What each state means is the node's (docs/ros.md, "Managed
nodes"); in short, the controller answers every measurement in every state
(v = 0 unless active), and the plant's simulation runs only while it is active.

:data:`AUTOSTART` (read-only, default true): configure and activate at start-up,
so that ``gear-sim session``, ``ros2 launch`` and a plain ``ros2 run`` run the
loop at once, as managed drivers usually do; false: the node starts
unconfigured and waits for ``ros2 lifecycle set NODE configure`` and
``activate``.  :func:`start_up` does that; :func:`state_label` is the state now; :func:`guard_change_state` keeps a
bad request to ``change_state`` (a transition that does not exist from the
current state, sent by id) from raising inside the executor (rclpy 7 does:
the node would stop) and answers it with ``success = False`` instead.
"""
from __future__ import annotations

from typing import Any

from gear_sim.spec import ParamSpec

#: configure and activate at start-up (both loop nodes)
AUTOSTART = ParamSpec("autostart", bool, True, read_only=True,
                      description="configure and activate the managed node at start-up (the loop runs at once); "
                                  "false: start unconfigured and wait for 'ros2 lifecycle set NODE configure' "
                                  "and 'activate'")


def start_up(node: Any, autostart: bool) -> None:
    """At start-up: with ``autostart`` configure and activate ``node`` (a LifecycleNode), else say it waits.

    Raises
    ------
    StartupError : a transition did not succeed (the node's callback refused or failed).
    """
    from rclpy.lifecycle import TransitionCallbackReturn

    from gear_sim.ros.parameters import StartupError

    name = node.get_fully_qualified_name()
    if not autostart:
        node.get_logger().info(f"autostart false: unconfigured; waiting for 'ros2 lifecycle set {name} configure' "
                               f"and 'activate'")
        return
    for label, trigger in (("configure", node.trigger_configure), ("activate", node.trigger_activate)):
        ret = trigger()
        if ret != TransitionCallbackReturn.SUCCESS:
            raise StartupError(f"autostart: the lifecycle transition '{label}' of {name} did not succeed ({ret})")


def state_label(node: Any) -> str:
    """The node's lifecycle state: ``unconfigured``, ``inactive``, ``active``, ``finalized`` (or a transition's).

    rclpy (7.1 and 9.1) has no public getter; this is what its ``get_state`` service answers.
    """
    return str(node._state_machine.current_state[1])


def guard_change_state(node: Any) -> None:
    """Answer a ``change_state`` request that cannot be carried out with ``success = False`` (and a warning).

    rclpy 7.1 raises ``RCLError`` from the service callback for a transition id that does not
    exist from the current state (``ros2 lifecycle set`` checks first; a raw client may not);
    rclpy 9 already answers False.  Either way the node keeps running.
    """
    service = getattr(node, "_service_change_state", None)
    if service is None:  # no communication interface
        return
    inner = service.callback

    def callback(request: Any, response: Any) -> Any:
        try:
            return inner(request, response)
        except Exception as exc:
            t = request.transition
            node.get_logger().warning(f"refused lifecycle transition id {t.id} label {t.label!r}: "
                                      f"{type(exc).__name__}: {exc}")
            response.success = False
            return response

    service.callback = callback
