# A 5 m depth step, Gauss-Seidel coupling (latency 0), default controller. The quintic reference
# lengthens with the step (ff_fraction: its feed-forward takes at most a quarter of the input
# margin; 2.13 s for 5 m) so feed-forward plus feedback stay within +-20 deg. Expected: within
# 0.1 m of 5 m by 7 s, >= 99 % certified, no planing contact. Run:
#   .venv/bin/python orchestrate.py scenarios/step_5m.yaml
name: step_5m
description: "5 m depth step, Gauss-Seidel coupling (latency 0), default controller, k_Rc = 1.0"

system:
  instances:
    controller:
      fmu: ../build/fmus/QMMController.fmu
      parameters: {}
      inputs: {z_ref: 0.0}
    plant:
      fmu: ../build/fmus/SupercavPlant.fmu
      parameters: {k_Rc: 1.0}
  connections:
    - {from: plant.z, to: controller.z}
    - {from: plant.w, to: controller.w}
    - {from: plant.theta, to: controller.theta}
    - {from: plant.q, to: controller.q}
    - {from: controller.delta_f, to: plant.delta_f}
    - {from: controller.delta_c, to: plant.delta_c}
  coupling: {scheme: gauss-seidel, order: [controller, plant]}   # command from y(t_k) over [t_k, t_k + T)

run:
  start_time: 0.0
  stop_time: 10.0
  step_size: 0.008
  events:
    - {time: 0.0, set: {controller.z_ref: 5.0}, description: depth step to 5 m}
  stop_when:
    - {signal: plant.z, abs_above: 20.0, reason: "depth beyond 20 m: diverged"}
    - {signal: plant.theta, abs_above: 0.5, reason: "pitch beyond 0.5 rad: outside the small-angle model"}
  record:
    decimation: 1
