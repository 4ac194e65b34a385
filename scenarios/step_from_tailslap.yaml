# The paper's 1 m depth step started during a tail slap (w0 = 1 m/s), with the real-time QMM
# step backed by the augmented-state sets (mode realtime_augmented, docs/augmented.md). In the
# plain realtime mode this case runs on the saturated-gain fallback and diverges (see
# campaigns/w0_modes.yaml); here the first samples take the augmented law until the state is
# inside the sets, then every sample is certified: expected settling within 1.5 s, no planing
# contact, |delta| < 20 deg. Nominal cavity (k_Rc = 1.0), box polytope, quintic reference. Run:
#   .venv/bin/python orchestrate.py scenarios/step_from_tailslap.yaml
name: step_from_tailslap
description: 1 m depth step from w0 = 1 m/s, mode realtime_augmented, k_Rc = 1.0

system:
  instances:
    controller:
      fmu: ../build/fmus/QMMController.fmu
      parameters: {mode: realtime_augmented}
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
  coupling: {scheme: gauss-seidel, order: [controller, plant]}

run:
  start_time: 0.0
  stop_time: 3.0
  step_size: 0.008
  events:
    - time: 0.0
      set: {controller.z_ref: 1.0}
      description: depth step to 1 m
  stop_when:                         # what the plain realtime mode runs into
    - {signal: plant.z, abs_above: 5.0, reason: "depth beyond 5 m: diverged"}
