# The paper's perturbed case: cavity radius scaled by k_Rc = 0.8 (-20 %), otherwise as
# paper_nominal.yaml (1 m step at t = 0, 10 s at T = 8 ms, default controller configuration).
name: paper_krc08
description: Paper's -20 % cavity-radius case, z_ref step 0 -> 1 m at t = 0, k_Rc = 0.8

system:
  instances:
    controller:
      fmu: ../build/fmus/QMMController.fmu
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
  coupling: {scheme: gauss-seidel, order: [controller, plant]}

run:
  stop_time: 10.0
  step_size: 0.008
  events:
    - {time: 0.0, set: {controller.z_ref: 1.0}, description: depth step to 1 m}
