# Robustness to the cavity radius as a distribution: 16 random cavity-radius scales k_Rc,
# uniform in [0.8, 1.2] (the paper's -20 % / +20 % as bounds instead of three runs), on the
# paper's nominal case (1 m depth step at t = 0) shortened to 3 s (the nominal run settles in
# about 0.9 s), with the controller in its "realtime" mode (certified precomputed shapes,
# ~0.2 ms per sample; "exact" solves the LMIs every sample, ~30 ms, ~40x slower). Run:
#   .venv/bin/python orchestrate.py sweep campaigns/krc_uniform.yaml --workers 2
name: krc_uniform
description: 16 random k_Rc in [0.8, 1.2] (seed 1), 1 m depth step, 3 s, realtime controller
base: ../scenarios/paper_nominal.yaml       # relative to this file's folder
overrides:                                  # merged into the base scenario for every run
  system: {instances: {controller: {parameters: {mode: realtime}}}}
  run:
    stop_time: 3.0
    stop_when:                              # a diverging run ends early, recorded as failed
      - {signal: plant.z, abs_above: 5.0, reason: "depth beyond 5 m: diverged"}
vary:
  k_Rc:                                     # a column of the results
    target: plant.k_Rc
    uniform: {low: 0.8, high: 1.2}
samples: 16
seed: 1
metrics:                                    # summary.json keys, one column each
  - settling_time_s
  - overshoot_percent
  - peak_abs_delta_f_deg
  - peak_abs_delta_c_deg
  - last_contact_time_s
  - fallback_count
  - final_time_s
keep_runs: false                            # true: keep runs/<id>/ (result.csv, summary.json, logs)
trace: {max_points: 376}                    # decimated z(t) per run for the envelope (3 s / 8 ms + 1)
executor: {kind: local}                     # --executor dask / --workers N on the command line
