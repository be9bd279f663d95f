# band5: band 5 (1.75 - 2.0): anti period doubling back to period-1; omega = 2.
# Written by scripts/gen_params.py from the nodes' parameter tables (do not edit by hand).
# A ROS 2 parameter file for both nodes (docs/ros.md):
#   gear-plant --ros-args --params-file msg_configs/band5.yaml
#   gear-controller --ros-args --params-file msg_configs/band5.yaml
#   ros2 run gear_sim plant --ros-args --params-file $(ros2 pkg prefix gear_sim)/share/gear_sim/msg_configs/band5.yaml
# Each node reads its own section, in any namespace (/**/plant: matches /robot1/plant too);
# a key a node does not know makes it refuse to start.
# Floating-point values need a decimal point (1.0, not 1): ROS parameters are strictly typed.
/**/plant:
  ros__parameters:
    # true: wait for the control of each sample before integrating it (deterministic, as fast as the
    # machine allows); false: real time, rate_hz samples per wall second; allowed: true/false
    lockstep: false
    # real-time mode: samples per wall-clock second (each advances simulation time by h); lockstep: the
    # pace while the controller is silent; allowed: (0, 20000]
    rate_hz: 100.0
    # sample time (dimensionless time units); must equal the controller's h; allowed: (0, 1]
    h: 0.01
    # RK4 steps per sample; allowed: [1, 10000]
    substeps: 10
    # damping ratio of the gear pair (>= 0)
    xi: 0.06
    # relative mesh stiffness fluctuation k1/k0, 0 <= k1 < 1; allowed: [0, 1)
    k1: 0.06
    # static transmission error amplitude em/b (>= 0)
    fe: 0.25
    # mean load Fav/(b k0) (dimensionless); allowed: any finite
    fav: 0.2
    # mesh frequency omega = omega_h/omega_0 (> 0); bands: 0.5, 0.8, 1.4, 1.6 (chaos), 2.0
    omega: 2.0
    # initial displacement u(0); allowed: any finite
    initial_u: 1.2
    # initial velocity u'(0); allowed: any finite
    initial_du: 0.0
    # standard deviation of the Gaussian noise added to the measured displacement (units of u); allowed:
    # >= 0
    noise_std: 0.0
    # seed of the measurement noise (numpy default_rng); same seed, same noise; allowed: [0, 2147483647]
    noise_seed: 0
    # |v| is clamped to this before it is applied (inf: no limit); clamps are counted; allowed: > 0
    actuator_limit: .inf
    # actuator interlock: before this simulation time the plant applies v = 0 whatever arrives (0: apply
    # whatever arrives); the controller's observer cannot see this gate; allowed: >= 0
    control_enable_time: 0.0
/**/controller:
  ros__parameters:
    # observer and law: 'han' (paper's model-assisted nonlinear ESO, v=-z3/b0), 'linear' (model-assisted
    # linear ESO, bandwidth omega_o, v=-z3/b0), 'plain' (nonlinear ESO without plant model, PD law to
    # setpoint); allowed: one of han, linear, plain
    observer: han
    # sample time of the observer (dimensionless time units); must equal the plant's sample time; read-
    # only while running, as the plant's (one sample time per loop); allowed: > 0
    h: 0.01
    # input gain of the control v in the model (dimensionless); paper: 1; allowed: > 0
    b0: 1.0
    # fal exponent of the z2 correction (0 < alpha1 <= 1; 1 = linear); allowed: (0, 1]
    alpha1: 0.5
    # fal exponent of the z3 correction (0 < alpha2 <= 1; 1 = linear); allowed: (0, 1]
    alpha2: 0.5
    # fal linear zone half-width of the z2 correction (units of u); allowed: > 0
    delta1: 0.05
    # fal linear zone half-width of the z3 correction (units of u); allowed: > 0
    delta2: 0.25
    # observer gain on z1 (1/time); paper: 1/h; beta1*h must be <= 2; allowed: > 0
    beta1: 100.0
    # observer gain on z2 (1/time^2); allowed: > 0
    beta2: 1200.0
    # observer gain on z3 (1/time^3); allowed: > 0
    beta3: 50000.0
    # damping ratio of the observer's nominal model (may differ from the plant's); allowed: >= 0
    xi: 0.06
    # mean load of the observer's nominal model (dimensionless; may differ from the plant's); allowed: any
    # finite
    fav: 0.2
    # control on (True) or off (False: v = 0, the observer keeps running); allowed: true/false
    enabled: true
    # control switches on at the first sample with t_k = k*h >= enable_time (time units); allowed: >= 0
    enable_time: 0.0
