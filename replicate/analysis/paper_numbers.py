"""The paper's reported numbers (docs/agent.md §9), in %, distances in metres, for side-by-side tables."""

# Table 1 (tab:idealized-ablation): semi-idealized, 120M frames, no DSR
TABLE1 = {
    "no_both": {"softspl": 68.30, "spl": 10.95, "success": 11.47},
    "no_info_bot": {"softspl": 77.24, "spl": 58.29, "success": 63.08},
    "no_aux": {"softspl": 69.95, "spl": 14.17, "success": 15.19},
    "aux_ib": {"softspl": 74.06, "spl": 59.68, "success": 67.20},
}

# Table 2 (tab:baselines-2019-setting): semi-idealized, val
TABLE2 = {
    "baseline": {"spl": 10.95, "softspl": 68.30, "success": 11.47, "distance_to_goal": 1.987},
    "datta": {"spl": 50.80, "softspl": 81.3, "success": 53.50, "distance_to_goal": 0.959},
    "aux_ib": {"spl": 65.59, "softspl": 76.39, "success": 74.95, "distance_to_goal": 0.756},
    "aux_ib_dsr": {"spl": 68.87, "softspl": 78.62, "success": 75.05, "distance_to_goal": 0.725},
}

# Table 3 (tab:baselines-2020-setting): realistic (HC2020), val
TABLE3 = {
    "baseline": {"spl": 2.83, "softspl": 50.71, "success": 3.92, "distance_to_goal": 2.666},
    "datta": {"spl": 4.70, "softspl": 57.60, "success": 6.00, "distance_to_goal": 1.843},
    "aux_ib": {"spl": 16.59, "softspl": 55.36, "success": 23.14, "distance_to_goal": 1.575},
    "aux_ib_dsr": {"spl": 19.86, "softspl": 60.20, "success": 26.66, "distance_to_goal": 1.474},
}

NAMES = {"aux_ib": "AUX+IB", "no_both": "No Both", "no_info_bot": "No Info Bot", "no_aux": "No AUX Loss",
         "aux_ib_dsr": "AUX+IB+DSR"}
