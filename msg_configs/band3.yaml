# band3: band 3 (1.0 - 1.5): period doubling; omega = 1.4.
# A ROS 2 parameter file for both nodes (docs/ros.md):
#   gear-plant --ros-args --params-file msg_configs/band3.yaml
#   gear-controller --ros-args --params-file msg_configs/band3.yaml
#   ros2 run gear_sim plant --ros-args --params-file $(ros2 pkg prefix gear_sim)/share/gear_sim/msg_configs/band3.yaml
# Each node reads its own section, in any namespace (/**/plant: matches /robot1/plant too);
# a key a node does not know makes it refuse to start.
# Floating-point values need a decimal point (1.0, not 1): ROS parameters are strictly typed.
/**/plant:
  ros__parameters:
    lockstep: false          # true: wait for the control of each sample (deterministic, as fast as possible)
    rate_hz: 100.0           # real time: samples per wall second (100 x h = 1 time unit per second)
    h: 0.01                  # sample time; must equal the controller's h
    substeps: 10             # RK4 steps per sample
    xi: 0.06
    k1: 0.06
    fe: 0.25
    fav: 0.2
    omega: 1.4
    initial_u: 1.2
    initial_du: 0.0
    noise_std: 0.0
    noise_seed: 0
    actuator_limit: .inf     # no clamp
    control_enable_time: 0.0 # actuator interlock off: apply whatever control arrives
/**/controller:
  ros__parameters:
    observer: han            # the paper's model-assisted nonlinear ESO
    h: 0.01
    b0: 1.0
    alpha1: 0.5
    alpha2: 0.5
    delta1: 0.05
    delta2: 0.25
    beta1: 100.0
    beta2: 1200.0
    beta3: 50000.0
    xi: 0.06                 # the observer's nominal model
    fav: 0.2
    enabled: true
    enable_time: 0.0         # control on from t = 0
