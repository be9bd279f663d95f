"""The tests read a ros2cli verb's answer without the middleware's log lines (ros_peers.without_middleware_log)."""
import subprocess

from ros_peers import without_middleware_log

#: what ``ros2 lifecycle set /plant activate`` can print on stdout on a loaded machine (Fast DDS, Jazzy)
LOADED_STDOUT = ("\x1b[37;1m2026-12-15 16:02:46.710 \x1b[31;1m[\x1b[37;1mRTPS_TRANSPORT_SHM\x1b[31;1m Error] "
             "\x1b[37mFailed init_port fastrtps_port7002: open_and_lock_file failed\x1b[34;1m -> Function "
             "\x1b[36mopen_port_internal\x1b[m\nTransitioning successful\n")


def test_the_middleware_log_moves_from_stdout_to_stderr():
    r = without_middleware_log(subprocess.CompletedProcess(["ros2"], 0, LOADED_STDOUT, "spin\n"))
    assert r.stdout == "Transitioning successful\n"
    assert r.stderr.startswith("spin\n") and "open_and_lock_file failed" in r.stderr
    assert r.returncode == 0


def test_the_tools_own_lines_stay_even_when_they_look_alike():
    out = ("Double value is: 0.8\n"
           "2026-12-15 16:02:46.710 [RTPS_TRANSPORT_SHM Warning] x\n"
           "node: 2026-12-15 16:02:46.710 [not a log line]\n")
    r = without_middleware_log(subprocess.CompletedProcess(["ros2"], 3, out, ""))
    assert r.stdout == "Double value is: 0.8\nnode: 2026-12-15 16:02:46.710 [not a log line]\n"
    assert r.returncode == 3
