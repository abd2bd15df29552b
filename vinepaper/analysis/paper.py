"""The paper's reported numbers (Table 1, step counts, training curves), for side-by-side comparisons."""

from __future__ import annotations

#: Table 1: (scenario, metric) -> {method: (median, q25, q75) or a single value}. Medians over ten seeds.
TABLE1 = {
    ("1", "path_length_m"): {"sac": (24.62, 24.22, 25.09), "td3": (23.55, 23.35, 23.98),
                             "ppo": (24.42, 23.94, 24.68), "weighted_astar": 26.91, "straight_line": 23.33},
    ("1", "avg_impassability_pct"): {"sac": (11.40, 10.20, 12.70), "td3": (18.35, 17.00, 19.30),
                                     "ppo": (12.50, 12.20, 14.10), "weighted_astar": 9.79},
    ("1", "max_impassability_pct"): {"sac": (47.95, 44.40, 53.27), "td3": (62.00, 58.50, 62.50),
                                     "ppo": (49.23, 46.07, 57.87), "weighted_astar": 33.62},
    ("2", "path_length_m"): {"sac": (36.80, 35.40, 37.44), "td3": (32.84, 32.31, 33.50),
                             "ppo": (33.75, 33.32, 34.70), "weighted_astar": 38.52, "straight_line": 31.72},
    ("2", "avg_impassability_pct"): {"sac": (19.88, 19.16, 21.30), "td3": (13.80, 13.40, 16.60),
                                     "ppo": (16.50, 15.20, 17.20), "weighted_astar": 15.81},
    ("2", "max_impassability_pct"): {"sac": (68.95, 59.96, 72.90), "td3": (57.36, 40.75, 69.92),
                                     "ppo": (57.77, 56.82, 65.03), "weighted_astar": 46.64},
}

#: Control steps to finish each test scenario (Sec. 5.2).
STEPS = {"ppo": (291, 281), "sac": (345, 431), "td3": (346, 390)}


def paper_value(scenario: str, metric: str, method: str):
    """The paper's value for one cell of Table 1 (a median for the agents), or None where it has none."""
    entry = TABLE1.get((str(scenario), metric), {}).get(method)
    if entry is None:
        return None
    return entry[0] if isinstance(entry, tuple) else entry
