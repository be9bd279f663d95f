"""gear_sim.ros.runtime.run_node: a ROS teardown that hangs after the node has finished does not keep the
process from exiting with the node's status (a real rclpy node in a child process)."""
from __future__ import annotations

import sys
import textwrap
import time

import pytest

from ros_peers import run_or_dump

pytestmark = pytest.mark.ros

#: a node that finishes at once with exit status 3, whose destroy_node then hangs (or not)
SCRIPT = textwrap.dedent("""
    import sys, time
    from rclpy.node import Node
    from gear_sim.ros import runtime

    runtime.TEARDOWN_TIMEOUT_S = 1.0
    HANG = sys.argv[1] == "hang"

    class Finishing(Node):
        executor_kind = "single"
        exit_status = 3

        def start(self, executor):
            pass

        def run(self):
            self.stop.set("done")

        def finish(self, reason):
            print(f"finished: {reason}", flush=True)

        def destroy_node(self):
            if HANG:
                time.sleep(120)
            super().destroy_node()

    def build(args, stop, context):
        node = Finishing("gear_test_teardown", context=context)
        node.stop = stop
        return node

    sys.exit(runtime.run_node("teardown-test", build, []))
""")


@pytest.mark.parametrize("hang", [True, False])
def test_a_hung_teardown_is_cut_off_with_the_stacks_and_the_nodes_status(ros_env, hang):
    t0 = time.monotonic()
    p = run_or_dump([sys.executable, "-c", SCRIPT, "hang" if hang else "clean"], env=ros_env, timeout=60)
    took = time.monotonic() - t0
    assert p.returncode == 3, (p.returncode, p.stdout, p.stderr)
    assert "finished: done" in p.stdout
    said = "teardown-test: the ROS teardown did not finish within 1 s"
    if hang:
        assert said in p.stderr and "in destroy_node" in p.stderr, p.stderr  # the stack of where it hung
        assert took < 30  # not the 120 s of the hang
    else:
        assert said not in p.stderr, p.stderr
