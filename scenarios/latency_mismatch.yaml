# What a wrong fixed latency does: command_latency = 1 (the Jacobi design) in a Gauss-Seidel loop,
# where the command acts in the sample of its measurement. The controller runs the design it was
# told to, flags every sample after the second with status 6 (LATENCY_MISMATCH) and writes a
# warning naming both latencies to controller.log; the one-sample design is unstable at latency 0
# (command-latency.md), so a stop condition ends the run. Use command_latency auto (default). Run:
#   .venv/bin/python orchestrate.py scenarios/latency_mismatch.yaml
name: latency_mismatch
description: "command_latency 1 under Gauss-Seidel coupling: the mismatch is flagged (status 6, warning)"

system:
  instances:
    controller:
      fmu: ../build/fmus/QMMController.fmu
      parameters: {command_latency: 1}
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
  stop_time: 3.0
  step_size: 0.008
  events:
    - {time: 0.0, set: {controller.z_ref: 1.0}, description: depth step to 1 m}
  stop_when:
    - {signal: plant.z, abs_above: 20.0, reason: "depth beyond 20 m: diverged"}
    - {signal: plant.theta, abs_above: 0.5, reason: "pitch beyond 0.5 rad: outside the small-angle model"}
  record:
    decimation: 1
