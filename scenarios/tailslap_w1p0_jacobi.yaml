# Tail-slap start: w0 = 1.0 m/s (pre-history held at it), hold z_ref = 0, Jacobi coupling (one sample of latency),
# default controller. Expected: back within 2 cm and 5 cm/s by 3 s, no planing contact (the
# start lies outside the certified sets: the first samples may take the documented fallback).
# Run:
#   .venv/bin/python orchestrate.py scenarios/tailslap_w1p0_jacobi.yaml
name: tailslap_w1p0_jacobi
description: "Tail slap w0 = 1.0 m/s, hold depth, Jacobi coupling (one sample of latency), default controller, k_Rc = 1.0"

system:
  instances:
    controller:
      fmu: ../build/fmus/QMMController.fmu
      parameters: {}
      inputs: {z_ref: 0.0}
    plant:
      fmu: ../build/fmus/SupercavPlant.fmu
      parameters: {k_Rc: 1.0, w0: 1.0}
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
  stop_time: 5.0
  step_size: 0.008
  stop_when:
    - {signal: plant.z, abs_above: 20.0, reason: "depth beyond 20 m: diverged"}
    - {signal: plant.theta, abs_above: 0.5, reason: "pitch beyond 0.5 rad: outside the small-angle model"}
  record:
    decimation: 1
