"""QoS profiles of the gear loop topics (docs/ros.md, "QoS").

Loop topics (``gear/displacement``, ``gear/control``): RELIABLE, VOLATILE,
KEEP_LAST depth 10.

* RELIABLE: in lockstep the plant waits for the answer to each sample; a lost
  message would stall it until the timeout.  On one machine retransmissions
  cost nothing measurable (docs/ros.md, benchmark).
* VOLATILE: a control or a measurement from before a subscriber joined is
  stale; it must not be replayed to a late joiner.
* KEEP_LAST 10: a reader that stalls briefly (up to 10 ms at 1 kHz) still
  gets every sample, so the observer sees each measurement once (each of its
  updates assumes one sample time h) and the plant can match each answer to
  its sample by order; a reader that cannot keep up at all is at most 10
  samples behind (a deeper queue, tried with 100, left an overloaded
  controller answering 26 ms old measurements).  KEEP_LAST never blocks the
  writer.  The price: a reader descheduled for longer than 10 samples' worth
  of arrivals loses the oldest ones, silently (the middleware's receive thread
  keeps filling the queue while the executor does not take).  A replay
  delivers the recorded bursts (a recorder's receive times come in batches)
  and must lose nothing, so the controller's ``measurement_queue_depth``
  parameter can make its subscription KEEP_ALL (:func:`measurement_qos`).

State topics (``gear/plant_state``, ``gear/observer_state``): RELIABLE,
VOLATILE, KEEP_LAST 100, so that a recorder or a plotter that falls behind for
up to 100 samples loses nothing, and one that falls further behind never
slows the loop.

``/clock``: RELIABLE, VOLATILE, KEEP_LAST 1 (only the newest time matters;
reliable writers also match the BEST_EFFORT subscription rclpy's time source
uses for ``use_sim_time``).

Diagnostics: RELIABLE, VOLATILE, KEEP_LAST 10, about 1 Hz.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def _profile(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


#: gear/displacement and gear/control
LOOP_QOS = _profile(10)


def measurement_qos(depth: int) -> QoSProfile:
    """The controller's gear/displacement subscription: :data:`LOOP_QOS` with this KEEP_LAST depth, or
    KEEP_ALL for 0 (RELIABLE then holds every measurement until the executor takes it)."""
    if depth == 0:
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    return _profile(depth)

#: gear/plant_state and gear/observer_state
STATE_QOS = _profile(100)
#: /clock
CLOCK_QOS = _profile(1)
#: gear/plant/diagnostics and gear/controller/diagnostics
DIAGNOSTICS_QOS = _profile(10)
#: the controller's subscription of /clock (matches any publisher)
CLOCK_SUB_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                           reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)

#: default topic names (relative: a node namespace or a remapping moves them)
TOPIC_DISPLACEMENT = "gear/displacement"
TOPIC_CONTROL = "gear/control"
TOPIC_PLANT_STATE = "gear/plant_state"
TOPIC_OBSERVER_STATE = "gear/observer_state"
TOPIC_PLANT_DIAGNOSTICS = "gear/plant/diagnostics"
TOPIC_CONTROLLER_DIAGNOSTICS = "gear/controller/diagnostics"
TOPIC_CLOCK = "/clock"

#: labels of the Float64MultiArray state topics (SPEC §4)
PLANT_STATE_LABEL = "t,x1,x2,x3,v"
OBSERVER_STATE_LABEL = "t,z1,z2,z3,v"
