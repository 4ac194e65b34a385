# The paper's 1 m depth step (k_Rc = 0.8) under Jacobi coupling (libcosim/OSP's fixed-step
# algorithm, most real-time masters): the command computed from y(t_k) acts over [t_k+1, t_k+2),
# one sample of command latency. The default controller (command_latency auto) detects it at
# the second sample and runs its latency-1 sets (docs/latency.md). Expected: settling within
# 2.5 s, >= 99 % of samples certified (status 0), no planing contact. Run:
#   .venv/bin/python orchestrate.py scenarios/paper_krc08_jacobi.yaml
name: paper_krc08_jacobi
description: "Paper's 1 m step, k_Rc = 0.8, Jacobi coupling (one sample of command latency), default controller"

system:
  instances:
    controller:
      fmu: ../build/fmus/QMMController.fmu
      parameters: {}
      inputs: {z_ref: 0.0}
    plant:
      fmu: ../build/fmus/SupercavPlant.fmu
      parameters: {k_Rc: 0.8}
  connections:
    - {from: plant.z, to: controller.z}
    - {from: plant.w, to: controller.w}
    - {from: plant.theta, to: controller.theta}
    - {from: plant.q, to: controller.q}
    - {from: controller.delta_f, to: plant.delta_f}
    - {from: controller.delta_c, to: plant.delta_c}
  coupling: {scheme: jacobi}              # both FMUs step from the values at t_k: the command acts one sample later

run:
  start_time: 0.0
  stop_time: 10.0
  step_size: 0.008
  events:
    - {time: 0.0, set: {controller.z_ref: 1.0}, description: depth step to 1 m}
  stop_when:
    - {signal: plant.z, abs_above: 20.0, reason: "depth beyond 20 m: diverged"}
    - {signal: plant.theta, abs_above: 0.5, reason: "pitch beyond 0.5 rad: outside the small-angle model"}
  record:
    decimation: 1
