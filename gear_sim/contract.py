"""The loop's topic contract (docs/ros.md, "Topics"), written once; no ROS imports.

Every topic the plant and the controller exchange, the clock and both
diagnostics: its role, its default name (relative names move with a node
namespace or a remapping; ``/clock`` is absolute), its message type, the
labels of its Float64MultiArray rows, the QoS its publisher offers and who
publishes it.  The nodes, the recorder, replay, reports, the session and the
tests all read their names, types and profiles from here, so "where do I add
a topic" has one answer: :data:`TOPICS`.

QoS (docs/ros.md, "QoS"):

* loop topics (displacement, control): RELIABLE, VOLATILE, KEEP_LAST 10.
  RELIABLE: in lockstep the plant waits for the answer to each sample, a lost
  message would stall it until the timeout.  VOLATILE: a value from before a
  subscriber joined is stale and must not reach a late joiner.  KEEP_LAST 10:
  a reader that stalls briefly (10 ms at 1 kHz) still gets every sample; one
  that cannot keep up at all is at most 10 samples behind (a deeper queue,
  tried with 100, left an overloaded controller answering 26 ms old
  measurements).  KEEP_LAST never blocks the writer.  The price: a reader
  descheduled for longer than 10 samples' worth of arrivals loses the oldest
  ones, silently (the middleware's receive thread keeps filling the queue while
  the executor does not take).  A replay delivers the recorded bursts (a
  recorder's receive times come in batches) and must lose nothing, so the
  controller's ``measurement_queue_depth`` parameter can make its subscription
  KEEP_ALL (``gear_sim.ros.messages.measurement_qos``).
* state topics (plant_state, observer_state): RELIABLE, VOLATILE, KEEP_LAST
  100, so that a recorder or a plotter that falls behind for up to 100 samples
  loses nothing, and one that falls further behind never slows the loop.
* ``gear/plant/applied_input`` (not recorded; :data:`APPLIED_INPUT`): RELIABLE, TRANSIENT_LOCAL,
  KEEP_LAST 256.  In real time the plant sends a row for every sample (in blocks of 8), so a
  controller that resumes after a stall must still find, in the writer's history, the rows of every sample it predicts through (up to
  max_prediction_samples = 50), of the measurements queued after them and of the samples the plant ran
  before the middleware's repair reached it: 64 rows lost the first ones of a 45-sample gap (a test
  that stops the controller, 400 Hz), and the observer stayed off for good.  TRANSIENT_LOCAL: a
  controller matched late still gets the recent news.
* ``/clock``: RELIABLE, VOLATILE, KEEP_LAST 1 (only the newest time matters;
  reliable writers also match the BEST_EFFORT subscription rclpy's time source
  uses for ``use_sim_time``).  The controller subscribes with
  :data:`CLOCK_SUBSCRIPTION_QOS` (BEST_EFFORT: matches any publisher).
* diagnostics (the labelled arrays and ``/diagnostics``): RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 10, about
  1 Hz.  TRANSIENT_LOCAL so that a late recorder still gets the first ones; such a writer also matches the
  VOLATILE and BEST_EFFORT readers of the standard tools (rqt_robot_monitor, the aggregator, Foxglove).

``/diagnostics`` is the standard topic (``diagnostic_msgs/DiagnosticArray``), absolute as ROS
tools expect it, so it does not move with a namespace: both nodes of every loop in the domain
publish on it (:data:`ANY_NODE`) and tell themselves apart by their status names
(``"robot1/plant: loop"``, :mod:`gear_sim.ros.diagnostics`).  The recorder records it by default, as
rosbag users expect; a topic of several writers has no single sequence of numbers, so the
completeness check skips it (:attr:`Topic.shared`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from gear_sim.qos import QosRecord

FLOAT64 = "std_msgs/msg/Float64"
FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
CLOCK = "rosgraph_msgs/msg/Clock"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
#: the publisher of a topic that every node of the loop publishes
ANY_NODE = "any"


def _reliable(depth: int) -> QosRecord:
    return QosRecord(history="keep_last", depth=depth, reliability="reliable", durability="volatile")


#: the history a node's RELIABLE KEEP_LAST *writer* of a loop or state topic or /clock keeps (the
#: readers keep their own depth, above): what it retransmits to a reader that fell behind, a
#: recorder descheduled for a while.  Lockstep flow control keeps a writer at most
#: ``lockstep_recorder_lag`` + 2 messages ahead of what the recorder received, so the lag is bounded
#: by this depth less :data:`LAG_MARGIN`.  Not deeper: Fast DDS does work proportional to the depth
#: once every depth messages of a writer, in the publishing thread (docs/ros.md, "QoS", has the figures)
PUBLISHER_HISTORY_DEPTH = 256
#: what a lockstep recorder's lag must stay below a writer's history by (the messages in flight)
LAG_MARGIN = 8

#: gear/displacement and gear/control
LOOP_QOS = _reliable(10)
#: gear/plant_state and gear/observer_state
STATE_QOS = _reliable(100)
#: /clock
CLOCK_QOS = _reliable(1)
#: the two diagnostics topics: transient local, so that a recorder that subscribes after a node started
#: still gets the diagnostics published before (the last 10)
DIAGNOSTICS_QOS = QosRecord(history="keep_last", depth=10, reliability="reliable", durability="transient_local")
#: a subscription of /clock that matches any publisher
CLOCK_SUBSCRIPTION_QOS = QosRecord(history="keep_last", depth=1, reliability="best_effort",
                                   durability="volatile")


@dataclass(frozen=True)
class Topic:
    """One topic of the contract.

    Attributes
    ----------
    role : short name used in code and reports (``"displacement"``, ...).
    name : default name; relative names resolve against the node's namespace.
    type : ROS message type, ``pkg/msg/Type``.
    qos : the profile the publisher offers.
    publisher : ``"plant"``, ``"controller"`` or :data:`ANY_NODE` (every node of every loop).
    labels : column labels of a Float64MultiArray row (its ``layout.dim[0].label``), else None.
    description : one line.
    """

    role: str
    name: str
    type: str
    qos: QosRecord
    publisher: str
    labels: Optional[tuple[str, ...]] = None
    description: str = ""

    @property
    def label(self) -> str:
        """The labels joined by commas, as the array's ``layout.dim[0].label`` carries them."""
        return ",".join(self.labels or ())

    @property
    def shared(self) -> bool:
        """Published by several nodes (of several loops): no one sequence of publication numbers."""
        return self.publisher == ANY_NODE

    def resolve(self, namespace: str = "") -> str:
        """The absolute name in ``namespace`` (``""`` or ``"/"``: the root)."""
        return resolve_name(self.name, namespace)


def resolve_name(name: str, namespace: str = "") -> str:
    """An absolute topic name: ``name`` itself if absolute, else ``namespace/name``."""
    if name.startswith("/"):
        return name
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{name}"


DISPLACEMENT = Topic("displacement", "gear/displacement", FLOAT64, LOOP_QOS, "plant",
                     description="measured relative displacement y_k = u(t_k) + noise")
CONTROL = Topic("control", "gear/control", FLOAT64, LOOP_QOS, "controller",
                description="control v_k to hold over [t_k, t_k + h)")
PLANT_STATE = Topic("plant_state", "gear/plant_state", FLOAT64_ARRAY, STATE_QOS, "plant",
                    labels=("t", "x1", "x2", "x3", "v"),
                    description="ground truth at t_k and the v applied over [t_k, t_k + h)")
OBSERVER_STATE = Topic("observer_state", "gear/observer_state", FLOAT64_ARRAY, STATE_QOS, "controller",
                       labels=("t", "z1", "z2", "z3", "v"),
                       description="t_k, the estimates after the update with y_k, and v_k")


def state_row_due(k: int, every: int) -> bool:
    """Whether sample k's row goes on gear/plant_state when the state is published every ``every`` samples
    (``state_publish_every``): the samples with k % every == 0.  The controller's row made from y_k holds
    estimates that refer to sample k + 1, so it goes out where ``state_row_due(k + 1, every)``: the two
    topics then have the same samples, and every estimate recorded has its truth."""
    return every == 1 or k % every == 0


CLOCK_TOPIC = Topic("clock", "/clock", CLOCK, CLOCK_QOS, "plant",
                    description="simulation time t_k (the plant is the clock source)")
PLANT_DIAGNOSTICS = Topic("plant_diagnostics", "gear/plant/diagnostics", FLOAT64_ARRAY, DIAGNOSTICS_QOS,
                          "plant", description="labelled loop statistics of the plant, about 1 Hz")
CONTROLLER_DIAGNOSTICS = Topic("controller_diagnostics", "gear/controller/diagnostics", FLOAT64_ARRAY,
                               DIAGNOSTICS_QOS, "controller",
                               description="labelled loop statistics of the controller, about 1 Hz")
DIAGNOSTICS = Topic("diagnostics", "/diagnostics", DIAGNOSTIC_ARRAY, DIAGNOSTICS_QOS, ANY_NODE,
                    description="standard diagnostics: per node one status (OK/WARN/ERROR, the loop "
                                "statistics as key-value pairs), about 1 Hz")

#: the plant's news for an observer that integrates the applied input (``observer_input = applied``):
#: a row, before the next measurement, for a sample where the plant applied another v than the
#: control that answered it (a late or lost control held or decayed, the fail-safe, the clamp, the
#: interlock); in real time also a row for every other sample, in blocks of 8 rows (two dimensions,
#: ``samples`` over ``t,v``) sent with gear/plant_state after the round trip, not before the next
#: measurement, where it would cost the round trip its tail (bench/bench_loop.py).  Depth: see the
#: module docstring.  Not a recorded topic: gear/plant_state carries the applied v of every sample,
#: and the control what was sent.
APPLIED_INPUT_QOS = QosRecord(history="keep_last", depth=256, reliability="reliable", durability="transient_local")
APPLIED_INPUT = Topic("applied_input", "gear/plant/applied_input", FLOAT64_ARRAY, APPLIED_INPUT_QOS, "plant",
                      labels=("t", "v"),
                      description="t_k and the v applied over [t_k, t_k + h): where that is not the control that "
                                  "answered y_k, before y_{k+1}; in real time also every other sample (blocks of 8), "
                                  "with gear/plant_state")

#: the recorder's progress for lockstep flow control (:mod:`gear_sim.loop.progress`); not a loop topic
RECORDER_PROGRESS = Topic("recorder_progress", "gear/recorder/progress", FLOAT64_ARRAY, _reliable(10), "recorder",
                          description="per recorded topic, the highest publisher sequence number the recorder took")

#: every topic of the loop, in the order recorders list them
TOPICS: tuple[Topic, ...] = (DISPLACEMENT, CONTROL, PLANT_STATE, OBSERVER_STATE, CLOCK_TOPIC,
                             PLANT_DIAGNOSTICS, CONTROLLER_DIAGNOSTICS, DIAGNOSTICS)
#: the names of :data:`TOPICS` (relative to a node's namespace): what a recorder records by default
TOPIC_NAMES: tuple[str, ...] = tuple(t.name for t in TOPICS)
#: role -> topic
BY_ROLE: dict[str, Topic] = {t.role: t for t in TOPICS}


def topics_of(publisher: str) -> tuple[Topic, ...]:
    """The topics one node (``"plant"`` or ``"controller"``) publishes (without the shared ``/diagnostics``)."""
    return tuple(t for t in TOPICS if t.publisher == publisher)


__all__ = ["Topic", "TOPICS", "TOPIC_NAMES", "BY_ROLE", "DISPLACEMENT", "CONTROL", "PLANT_STATE", "OBSERVER_STATE",
           "CLOCK_TOPIC", "PLANT_DIAGNOSTICS", "CONTROLLER_DIAGNOSTICS", "DIAGNOSTICS", "ANY_NODE",
           "DIAGNOSTIC_ARRAY", "RECORDER_PROGRESS", "LOOP_QOS", "STATE_QOS", "CLOCK_QOS", "PUBLISHER_HISTORY_DEPTH",
           "LAG_MARGIN", "DIAGNOSTICS_QOS", "CLOCK_SUBSCRIPTION_QOS", "APPLIED_INPUT", "APPLIED_INPUT_QOS", "FLOAT64",
           "FLOAT64_ARRAY", "CLOCK", "resolve_name", "state_row_due",
           "topics_of"]
