# The paper's reported numbers, every cell of Tables 1-4 and every number in its text (docs/agent.md §9), for the
# tables and notebooks that put the kit's results beside them. Metrics in %, distance_to_goal in metres.
# Loaded by replicate/analysis/paper_numbers.py; tests/test_paper_numbers.py checks the text's differences
# against the table cells they come from.
tables:
  table1:
    label: tab:idealized-ablation
    title: Ablation, semi-idealized setting, 120M frames, no DSR (compiles as Table A1)
    setting: semi_idealized
    split: val
    frames: 120000000
    rows:
      no_both: {softspl: 68.30, spl: 10.95, success: 11.47}
      no_info_bot: {softspl: 77.24, spl: 58.29, success: 63.08}
      no_aux: {softspl: 69.95, spl: 14.17, success: 15.19}
      aux_ib: {softspl: 74.06, spl: 59.68, success: 67.20}
  table2:
    label: tab:baselines-2019-setting
    title: Baselines, semi-idealized setting
    setting: semi_idealized
    split: val
    frames: 300000000
    note: the text's budget for the baselines; the Baseline row repeats Table 1's No Both, trained for 120M
    rows:
      baseline: {spl: 10.95, softspl: 68.30, success: 11.47, distance_to_goal: 1.987}
      odometry_baseline: {spl: 50.80, softspl: 81.3, success: 53.50, distance_to_goal: 0.959}
      aux_ib: {spl: 65.59, softspl: 76.39, success: 74.95, distance_to_goal: 0.756}
      aux_ib_dsr: {spl: 68.87, softspl: 78.62, success: 75.05, distance_to_goal: 0.725}
  table3:
    label: tab:baselines-2020-setting
    title: Baselines, realistic setting (Habitat Challenge 2020)
    setting: realistic
    split: val
    frames: 350000000
    note: the text's budget "for all experiments"; the realistic ablation figure's caption says 300M
    rows:
      baseline: {spl: 2.83, softspl: 50.71, success: 3.92, distance_to_goal: 2.666}
      odometry_baseline: {spl: 4.70, softspl: 57.60, success: 6.00, distance_to_goal: 1.843}
      aux_ib: {spl: 16.59, softspl: 55.36, success: 23.14, distance_to_goal: 1.575}
      aux_ib_dsr: {spl: 19.86, softspl: 60.20, success: 26.66, distance_to_goal: 1.474}
  table4:
    label: tab:habitat-challenge-2020-results
    title: Habitat Challenge 2020 online leaderboard
    setting: realistic
    split: test
    rows:
      rgbd_ddppo_baseline: {spl: 0.10, softspl: 3.80, success: 0.30, distance_to_goal: 6.93, exec_time: null}
      odometry_baseline: {spl: 11.9, softspl: 58.6, success: 15.7, distance_to_goal: 2.23, exec_time: 2h 18m}
      aux_ib_dsr: {spl: 12.2, softspl: 56.1, success: 16.3, distance_to_goal: 2.08, exec_time: 2h 42m}
      occupancy_anticipation: {spl: 22.0, softspl: 47.0, success: 29.0, distance_to_goal: 2.57, exec_time: 11h 4m}
      dan: {spl: 37.7, softspl: 52.1, success: 64.5, distance_to_goal: 0.69, exec_time: 1d 13h 29m}
      vo: {spl: 52.5, softspl: 66.5, success: 71.7, distance_to_goal: 0.80, exec_time: 5h 49m}
# Numbers the text states. A difference names the two cells it is (a - b); a value stands alone.
text:
  - {what: "semi-idealized, AUX+IB+DSR over the baseline", metric: spl, difference: 57.92,
     a: [table2, aux_ib_dsr], b: [table2, baseline]}
  - {what: "semi-idealized, AUX+IB+DSR over the odometry baseline", metric: spl, difference: 18.07,
     a: [table2, aux_ib_dsr], b: [table2, odometry_baseline]}
  - {what: "semi-idealized, AUX+IB+DSR over the odometry baseline", metric: success, difference: 21.55,
     a: [table2, aux_ib_dsr], b: [table2, odometry_baseline]}
  - {what: "realistic, AUX+IB+DSR over the odometry baseline", metric: spl, difference: 15.16, also_written: 15.41,
     a: [table3, aux_ib_dsr], b: [table3, odometry_baseline]}
  - {what: "realistic, AUX+IB+DSR over the odometry baseline", metric: success, difference: 20.66,
     a: [table3, aux_ib_dsr], b: [table3, odometry_baseline]}
  - {what: "realistic, AUX+IB+DSR over the odometry baseline", metric: softspl, difference: 2.60,
     a: [table3, aux_ib_dsr], b: [table3, odometry_baseline]}
  - {what: "leaderboard, AUX+IB+DSR over the odometry baseline", metric: spl, difference: 0.3,
     a: [table4, aux_ib_dsr], b: [table4, odometry_baseline]}
  - {what: "leaderboard, AUX+IB+DSR over the odometry baseline", metric: success, difference: 0.6,
     a: [table4, aux_ib_dsr], b: [table4, odometry_baseline]}
  - {what: "leaderboard, AUX+IB+DSR over the odometry baseline", metric: softspl, difference: -2.5,
     a: [table4, aux_ib_dsr], b: [table4, odometry_baseline]}
  - {what: "semi-idealized, AUX+IB with the pretrained encoder at 120M frames", metric: spl, value: 59.68,
     same_as: [table1, aux_ib]}
  - {what: "semi-idealized, AUX+IB with the encoder trained from scratch at 120M frames", metric: spl, value: 20.9}
  - {what: "realistic ablation with DSR, AUX+IB", metric: spl, value: 19.86, same_as: [table3, aux_ib_dsr]}
  - {what: "realistic ablation with DSR, No Info Bot", metric: spl, value: 16.55}
  - {what: "semi-idealized at 120M, the extra frames No Info Bot needs to reach AUX+IB's SPL and Success",
     metric: frames, range: [10000000, 20000000]}
