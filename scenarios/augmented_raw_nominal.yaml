# The paper's raw step (1 m at t = 0, no reference shaping) in the augmented-state mode:
# the controller selects, at every sample, the smallest stored nested ellipsoid of the
# augmented state xi = [x(k); x(k-1); x(k-2); x(k-3)] - x_ref that contains the measured state
# and applies its gain (no online LMI solve; docs/augmented.md). Expected: status 0 (certified)
# at every sample, aug_level moving from the outer sets to the innermost one, no planing contact.
# Nominal cavity (k_Rc = 1.0), the paper's box polytope.
# Run:
#   .venv/bin/python orchestrate.py scenarios/augmented_raw_nominal.yaml
name: augmented_raw_nominal
description: Augmented mode, raw 1 m step at t = 0, polytope box, k_Rc = 1.0

system:
  instances:                         # listed in stepping order: controller, then plant
    controller:
      fmu: ../build/fmus/QMMController.fmu   # relative to this file's folder
      parameters: {mode: augmented, reference: raw, polytope: box}   # mode set explicitly
      inputs: {z_ref: 0.0}           # start value; the step comes from run.events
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
  stop_time: 5.0
  step_size: 0.008
  events:
    - time: 0.0
      set: {controller.z_ref: 1.0}
      description: depth step to 1 m, applied raw
  # Not expected to trigger (every sample certified); guards a broken design file.
  stop_when:
    - {signal: plant.z, abs_above: 10.0, reason: "depth beyond 10 m: diverged"}
    - {signal: plant.theta, abs_above: 0.5, reason: "pitch beyond 0.5 rad: outside the small-angle model"}
  record:
    decimation: 1

metrics:                             # defaults for our two FMUs, spelled out; aug_level is recorded too
  depth: plant.z
  reference: controller.z_ref
  reference_applied: controller.z_ref_applied
  delta_f: controller.delta_f
  delta_c: controller.delta_c
  planing_force: plant.F_p
  contact: plant.contact
  solve_time: controller.solve_time
  status: controller.status
  settling_band: 0.02
  deflection_limit_deg: 20.0
