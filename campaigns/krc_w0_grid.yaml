# Grid over the cavity-radius scale k_Rc and the initial heave velocity w0 of the plant:
# 5 x 3 = 15 runs of the paper's nominal case (1 m depth step at t = 0), 3 s each, controller
# in its "realtime" mode. The failure map (report.failure_map) shows the outcome over the
# k_Rc x w0 plane. Run:
#   .venv/bin/python orchestrate.py sweep campaigns/krc_w0_grid.yaml --workers 2
name: krc_w0_grid
description: Grid k_Rc {0.8 .. 1.2} x w0 {-1, 0, 1} m/s, 1 m depth step, 3 s, realtime controller
base: ../scenarios/paper_nominal.yaml
overrides:
  system: {instances: {controller: {parameters: {mode: realtime}}}}
  run:
    stop_time: 3.0
    stop_when:                              # a diverging run ends early, recorded as failed
      - {signal: plant.z, abs_above: 5.0, reason: "depth beyond 5 m: diverged"}
vary:
  k_Rc:
    target: plant.k_Rc
    values: [0.8, 0.9, 1.0, 1.1, 1.2]
  w0:
    target: plant.w0                        # initial vertical velocity [m/s]
    linspace: {start: -1.0, stop: 1.0, num: 3}
metrics: [settling_time_s, overshoot_percent, peak_abs_delta_f_deg, peak_abs_delta_c_deg,
          last_contact_time_s, fallback_count, final_time_s]
report:
  failure_map: [k_Rc, w0]
