# The paper's nominal case: 1 m depth step at t = 0, nominal cavity (k_Rc = 1.0),
# 10 s at T = 8 ms, default QMM controller configuration. Run:
#   .venv/bin/python orchestrate.py scenarios/paper_nominal.yaml
name: paper_nominal
description: Paper's nominal case, z_ref step 0 -> 1 m at t = 0, k_Rc = 1.0

system:
  instances:                         # listed in stepping order: controller, then plant
    controller:
      fmu: ../build/fmus/QMMController.fmu   # relative to this file's folder
      parameters: {}                 # default configuration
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
  coupling:
    scheme: gauss-seidel             # the command computed from y(t_k) acts over [t_k, t_k + T)
    order: [controller, plant]

run:
  start_time: 0.0
  stop_time: 10.0
  step_size: 0.008
  events:
    - time: 0.0
      set: {controller.z_ref: 1.0}
      description: depth step to 1 m
  record:
    decimation: 1                    # signals: default = every output + unconnected inputs

metrics:                             # these are also the defaults for our two FMUs
  depth: plant.z
  reference: controller.z_ref
  reference_applied: controller.z_ref_applied
  w: plant.w
  theta: plant.theta
  q: plant.q
  delta_f: controller.delta_f
  delta_c: controller.delta_c
  planing_force: plant.F_p
  contact: plant.contact
  solve_time: controller.solve_time
  status: controller.status
  settling_band: 0.02
  deflection_limit_deg: 20.0
