# The paper's setup taken literally: the online LMIs solved at every sample (mode exact), the
# paper's box polytope and the raw 1 m step as the controller's reference (no shaping). The design notes expect it to be infeasible at k = 0 and
# to fall back (status != 0); the summary reports the outcome as it is.
name: paper_raw
description: Paper's raw setup (mode exact, polytope box, reference raw), 1 m step at t = 0, k_Rc = 1.0

system:
  instances:
    controller:
      fmu: ../build/fmus/QMMController.fmu
      parameters: {mode: exact, polytope: box, reference: raw, command_latency: 0}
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
  coupling: {scheme: gauss-seidel, order: [controller, plant]}

run:
  stop_time: 10.0
  step_size: 0.008
  events:
    - {time: 0.0, set: {controller.z_ref: 1.0}, description: depth step to 1 m}
  # The raw setup diverges; stop once the vehicle is far outside the model's range instead of
  # integrating to astronomic numbers (a requested end: exit 0, summary.stopped says why).
  stop_when:
    - {signal: plant.z, abs_above: 10.0, reason: "depth beyond 10 m: diverged"}
    - {signal: plant.theta, abs_above: 0.5, reason: "pitch beyond 0.5 rad: outside the small-angle model"}
