# The paper's 1 m depth step started from a vertical-velocity disturbance w0 (a tail slap), for
# the two real-time controller modes: "realtime" (the paper's LK QMM, default) and
# "realtime_augmented" (the same step backed by the offline augmented-state sets,
# docs/augmented.md). Shows where the LK fallback fails and the augmented sets certify. Run:
#   .venv/bin/python orchestrate.py sweep campaigns/w0_modes.yaml
name: w0_modes
description: 1 m step from w0 in [-1, 1] m/s, realtime vs realtime_augmented, k_Rc 1.0, 3 s
base: ../scenarios/paper_nominal.yaml
overrides:
  run:
    stop_time: 3.0
    stop_when:                              # a diverging run ends early, recorded as failed
      - {signal: plant.z, abs_above: 5.0, reason: "depth beyond 5 m: diverged"}
vary:
  mode:
    target: controller.mode
    values: [realtime, realtime_augmented]
  w0:
    target: plant.w0                        # initial vertical velocity [m/s]
    linspace: {start: -1.0, stop: 1.0, num: 5}
metrics: [settling_time_s, overshoot_percent, peak_abs_delta_f_deg, peak_abs_delta_c_deg,
          last_contact_time_s, fallback_count, final_time_s]
report:
  failure_map: [mode, w0]
