"""The plant node's ROS parameters (:data:`PLANT_PARAMETERS`, docs/ros.md has the same table)."""
from __future__ import annotations

from gear_sim.spec import INF, INT64_MAX, NodeParam

P = NodeParam

#: the plant node's parameters (docs/ros.md has the same table)
PLANT_PARAMETERS: tuple[NodeParam, ...] = (
    P("lockstep", bool, False, read_only=True,
      description="true: wait for the control of each sample before integrating it (deterministic, as fast as "
                  "the machine allows); false: real time, rate_hz samples per wall second"),
    P("rate_hz", float, 100.0, 0.0, 20000.0, min_inclusive=False,
      description="real-time mode: samples per wall-clock second (each advances simulation time by h); "
                  "lockstep: the pace while the controller is silent"),
    P("h", float, 0.01, 0.0, 1.0, min_inclusive=False, read_only=True,
      description="sample time (dimensionless time units); must equal the controller's h"),
    P("substeps", int, 10, 1, 10000, read_only=True, description="RK4 steps per sample"),
    P("xi", float, 0.06, 0.0, None, description="damping ratio of the gear pair (>= 0)"),
    P("k1", float, 0.06, 0.0, 1.0, max_inclusive=False,
      description="relative mesh stiffness fluctuation k1/k0, 0 <= k1 < 1"),
    P("fe", float, 0.25, 0.0, None, description="static transmission error amplitude em/b (>= 0)"),
    P("fav", float, 0.2, None, None, description="mean load Fav/(b k0) (dimensionless)"),
    P("omega", float, 1.0, 0.0, None, min_inclusive=False,
      description="mesh frequency omega = omega_h/omega_0 (> 0); bands: 0.5, 0.8, 1.4, 1.6 (chaos), 2.0"),
    P("initial_u", float, 1.2, None, None, read_only=True, description="initial displacement u(0)"),
    P("initial_du", float, 0.0, None, None, read_only=True, description="initial velocity u'(0)"),
    P("noise_std", float, 0.0, 0.0, None,
      description="standard deviation of the Gaussian noise added to the measured displacement (units of u)"),
    P("noise_seed", int, 0, 0, 2 ** 31 - 1, read_only=True,
      description="seed of the measurement noise (numpy default_rng); same seed, same noise"),
    P("actuator_limit", float, INF, 0.0, None, min_inclusive=False,
      description="|v| is clamped to this before it is applied (inf: no limit); clamps are counted"),
    P("control_enable_time", float, 0.0, 0.0, None,
      description="actuator interlock: before this simulation time the plant applies v = 0 whatever arrives "
                  "(0: apply whatever arrives); the controller's observer cannot see this gate"),
    P("control_timeout", float, 0.1, 0.0, 3600.0, min_inclusive=False,
      description="real time: wall seconds without a valid control before the plant applies zero control "
                  "(fail-safe)"),
    P("lockstep_timeout", float, 2.0, 0.0, 3600.0, min_inclusive=False,
      description="lockstep: wall seconds to wait for the control of one sample before fail-safe"),
    P("lockstep_max_rate_hz", float, 0.0, 0.0, 1.0e6,
      description="lockstep: at most this many samples per wall second, so that slow subscribers such as "
                  "a recorder keep up (0: as fast as the machine allows)"),
    P("wait_for_controller", bool, False, read_only=True,
      description="real time: do not start before a controller is connected (lockstep always waits)"),
    P("startup_timeout", float, 0.0, 0.0, 86400.0,
      read_only=True, description="give up (exit status 1) when no controller connected within this many wall "
                                  "seconds while waiting for one (0: wait for ever)"),
    P("max_samples", int, 0, 0, INT64_MAX, read_only=True,
      description="stop cleanly after this many samples (0: run until stopped)"),
    P("publish_clock", bool, True, description="publish the simulation time on /clock (one message per sample)"),
    P("diagnostics_period", float, 1.0, 0.05, 3600.0, read_only=True,
      description="wall seconds between loop statistics on gear/plant/diagnostics"),
    P("trajectory_file", str, "", read_only=True,
      description="if set, write every sample (t, y, x1, x2, x3, v) to this .npz file at shutdown"),
    P("busy_wait_us", int, 200, 0, 100000, read_only=True,
      description="real time: the tick thread sleeps until this many microseconds before each deadline, then "
                  "spins (trades CPU for jitter)"),
    P("realtime_priority", int, 0, 0, 99, read_only=True,
      description="SCHED_FIFO priority of the tick thread (0: normal scheduling; needs the privilege)"),
    P("executor", str, "events", choices=("events", "single"), read_only=True,
      description="rclpy executor: 'events' (rclpy.experimental.EventsExecutor) or 'single' "
                  "(SingleThreadedExecutor)"),
)

#: the plant parameters that are the gear model's (GearParams fields)
GEAR_FIELDS = ("xi", "k1", "fe", "fav", "omega")
