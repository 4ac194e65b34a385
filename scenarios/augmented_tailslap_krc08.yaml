# Tail-slap start: the vehicle starts at the depth reference (z_ref = 0) with a vertical
# velocity w0 = 1 m/s (pre-history held at it, i.e. it has been moving down for a while), the
# disturbance that the LK mode cannot certify (its certified w0 radius at rest is 0.41 m/s).
# The augmented-state mode (docs/augmented.md) certifies it from the first sample: expected
# status 0 at every sample, recovery to z = 0 without planing contact, |delta| < 20 deg.
# Perturbed cavity (k_Rc = 0.8): the controller uses the "hull" vertex set, the 5-vertex
# hull of the reachable (pi1, pi3) for k_Rc 0.8..1.2 (the paper's box does not contain
# the k_Rc = 0.8 case); its design model keeps k_Rc = 1.0 (model mismatch, as in
# paper_krc08.yaml / paper_krc12.yaml).
# Run:
#   .venv/bin/python orchestrate.py scenarios/augmented_tailslap_krc08.yaml
name: augmented_tailslap_krc08
description: Augmented mode, tail-slap start w0 = 1 m/s, hold z_ref = 0, polytope hull, k_Rc = 0.8

system:
  instances:
    controller:
      fmu: ../build/fmus/QMMController.fmu
      parameters: {mode: augmented, reference: raw, polytope: hull}
      inputs: {z_ref: 0.0}           # hold the depth
    plant:
      fmu: ../build/fmus/SupercavPlant.fmu
      parameters: {k_Rc: 0.8, w0: 1.0}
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
