"""The paper's reported numbers and claims, in one place (docs/model.md#results): Table 1, the control steps,
the training-curve landmarks and the qualitative findings of Sec. 5, for side-by-side comparisons."""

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


#: Training curves, mean of ten seeds (Sec. 5.4): where each agent's return starts, crosses zero or jumps.
CURVES = {
    "sac": {"start_return": -580, "crosses_zero_episode": 3000, "budget_episodes": 4000},
    "td3": {"plateau_return": -620, "plateau_until_episode": 2900, "first_jump_return": 200,
            "second_jump_episode": 5000, "final_return": (750, 850), "budget_episodes": 7000},
    "ppo": {"dip_return": -2900, "crosses_zero_episode": 8300, "budget_episodes": 20000},
}

#: Sec. 5.2: in how many of the six rollouts (3 agents x 2 scenarios) speed and impassability are positively
#: associated at zero lag.
SPEED_POSITIVE = (5, 6)


def paper_entry(scenario: str, metric: str, method: str):
    """One cell of Table 1 as published: ``(median, q25, q75)`` for an agent, a single value for a baseline,
    or None where the paper has none."""
    return TABLE1.get((str(scenario), metric), {}).get(method)


def paper_value(scenario: str, metric: str, method: str):
    """The paper's value for one cell of Table 1 (a median for the agents), or None where it has none."""
    entry = paper_entry(scenario, metric, method)
    if entry is None:
        return None
    return entry[0] if isinstance(entry, tuple) else entry


def _reversal() -> str:
    v = {(s, a): paper_value(s, "avg_impassability_pct", a) for s in ("1", "2") for a in ("sac", "td3")}
    return (f"SAC {v[('1', 'sac')]:.2f} vs TD3 {v[('1', 'td3')]:.2f} % (S1); "
            f"{v[('2', 'sac')]:.2f} vs {v[('2', 'td3')]:.2f} % (S2)")


def _steps() -> str:
    return "; ".join(f"{STEPS['ppo'][k]} vs {STEPS['sac'][k]} / {STEPS['td3'][k]} (S{k + 1})" for k in (0, 1))


#: The paper's qualitative findings (Sec. 5) that vinepaper checks: id -> (the claim, what the paper reports).
CLAIMS = {
    "paths_shorter_than_wastar": ("every agent's median path is shorter than weighted A*'s", "holds in both scenarios"),
    "peaks_above_wastar": ("every agent's median peak impassability is above weighted A*'s",
                           "holds in both scenarios"),
    "safety_reversal": ("the SAC/TD3 safety reversal: SAC safer than TD3 on scenario 1, less safe on scenario 2",
                        _reversal()),
    "ppo_in_the_middle": ("PPO is second of the three on every metric (never best, never worst)", "holds: 6 of 6"),
    "ppo_fewest_steps": ("PPO finishes in fewer control steps than SAC and TD3", _steps()),
    "speed_follows_terrain": ("forward speed and impassability are positively associated at zero lag in most "
                              "rollouts", f"{SPEED_POSITIVE[0]} of {SPEED_POSITIVE[1]} rollouts"),
}
