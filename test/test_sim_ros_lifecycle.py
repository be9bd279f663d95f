"""gear_sim.ros.lifecycle: autostart and the guarded change_state service, on real in-process rclpy lifecycle nodes.

(The nodes' states driven by the real ``ros2 lifecycle`` between processes: test_ros_lifecycle.py.)
"""
from __future__ import annotations

import pytest

rclpy = pytest.importorskip("rclpy")

from gear_sim.ros.lifecycle import AUTOSTART, guard_change_state, start_up, state_label  # noqa: E402
from gear_sim.ros.parameters import StartupError  # noqa: E402


def _node(context, refuse_configure: bool = False):
    from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

    class Node(LifecycleNode):
        def on_configure(self, state):
            return TransitionCallbackReturn.FAILURE if refuse_configure else TransitionCallbackReturn.SUCCESS

    return Node("gear_test_lifecycle", context=context)


def _state(node) -> str:
    from lifecycle_msgs.srv import GetState

    return node._service_get_state.callback(GetState.Request(), GetState.Response()).current_state.label


def test_autostart_is_a_read_only_bool_defaulting_to_true():
    assert (AUTOSTART.name, AUTOSTART.type, AUTOSTART.default, AUTOSTART.read_only) == ("autostart", bool, True, True)


def test_start_up_configures_and_activates_or_leaves_the_node_unconfigured(rclpy_context):
    node = _node(rclpy_context)
    try:
        start_up(node, autostart=False)
        assert _state(node) == "unconfigured" == state_label(node)
        start_up(node, autostart=True)
        assert _state(node) == "active" == state_label(node)
    finally:
        node.destroy_node()


def test_start_up_names_the_transition_that_failed(rclpy_context):
    node = _node(rclpy_context, refuse_configure=True)
    try:
        with pytest.raises(StartupError, match=r"autostart: the lifecycle transition 'configure' of "
                                               r"/gear_test_lifecycle did not succeed"):
            start_up(node, autostart=True)
        assert _state(node) == "unconfigured"
    finally:
        node.destroy_node()


def test_a_transition_that_does_not_exist_is_answered_false_and_the_state_stays(rclpy_context):
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    node = _node(rclpy_context)
    try:
        guard_change_state(node)
        start_up(node, autostart=True)
        call = node._service_change_state.callback
        for tid in (Transition.TRANSITION_ACTIVATE, Transition.TRANSITION_CONFIGURE, 99):  # not from 'active'
            req = ChangeState.Request()
            req.transition.id = tid
            assert call(req, ChangeState.Response()).success is False
            assert _state(node) == "active"
        req = ChangeState.Request()
        req.transition.label = "deactivate"
        assert call(req, ChangeState.Response()).success is True
        assert _state(node) == "inactive"
    finally:
        node.destroy_node()
