"""One caption per figure the pipeline writes, by file name (the results site prints it under the picture).
Plain data; a test checks every figure in ``figures/`` has one."""

from __future__ import annotations

import re

from vinepaper.paths import RunId

#: ``file-name pattern -> caption``; a pattern may hold ``{profile}``, ``{algo}`` and ``{seed}`` (one training run's
#: figure).
CAPTIONS = {
    "01_traction_saturation": "Track force against commanded motor torque: the friction limit saturates it (eqs. 1-2).",
    "01_step_responses": "Step responses of forward speed v and yaw rate ω to constant torques (eq. 3).",
    "01_turning": "Turning on the spot: opposite torques on the two sides.",
    "01_vertical_model": "The vertical sub-model: heave z over rough ground.",
    "01_integration_error": "Position error of the arc step and of Euler against a 100x finer reference.",
    "01_integration_error_vs_dt": "The same error as the control step grows.",
    "02_segments_routes": "The training segments and their routes on the aerial map.",
    "02_reward_terms": "Each reward term along one trajectory (eqs. 8-13).",
    "02_random_episodes": "How random and scripted policies end their episodes.",
    "03_planned_routes": "Every classical planner's route on both test scenarios.",
    "03_executed_routes": "The routes the robot drives when the pure-pursuit tracker executes each plan.",
    "03_query_cost": "What a query costs each planner as the route grows.",
    RunId.FIGURE_STEM: "Learning curve of one training run: episode return and periodic "
                                             "training-route success.",
    "fig1_map": "Fig. 1: the aerial passability map with the training segments and the test crops.",
    "fig2_window_hitbox": "Fig. 2: the robot's 20 x 20 local window and its 5 x 5 hitbox.",
    "fig3_trajectories_scenario1": "Fig. 3: every seed's executed trajectory on test scenario 1.",
    "fig3_trajectories_scenario2": "Fig. 3: every seed's executed trajectory on test scenario 2.",
    "fig4_speed_impassability": "Fig. 4: forward speed and the impassability under the robot along each route.",
    "fig4_lagged_correlation": "Fig. 4 (beyond the paper): the lagged correlation of speed and impassability.",
    "fig5_metrics_over_seeds": "Fig. 5: each Table 1 metric over the seeds that finished, beside W-A*.",
    "fig6_training_curves": "Fig. 6: training reward against the episode budget, every seed.",
    "learning_success_training_routes": "Periodic training-route success of every run: the best value chose the "
                                        "published checkpoint (a selection score, not performance).",
    "stats_iqm": "Interquartile means over seeds and scenarios with 95 % stratified bootstrap intervals.",
    "perturbed_finished": "The perturbed-rollout protocol: each seed's share of 32 perturbed rollouts finished, the "
                          "mean over seeds with its 95 % interval, and the nominal rollout.",
    "crops_sensitivity": "Every method on 20 alternative crops per test scenario, beside vinepaper's chosen crop "
                         "and the paper's number.",
    "anim_{algo}_scenario1": "One seed driving test scenario 1, animated.",
    "benchmark_split": "The benchmark's split of the aerial map: the training region and the held-out one.",
    "benchmark_gallery_aerial": "The benchmark's aerial scenarios with their waypoints.",
    "benchmark_gallery_synthetic": "The benchmark's synthetic vineyards with their waypoints.",
    "benchmark_legs_finished": "Legs finished per agent on the benchmark, with bootstrap intervals over scenarios "
                               "and seeds.",
    "benchmark_failure_cases": "How legs fail: pinned, left the crop, spinning, stalled.",
    "benchmark_hybrid_k_sweep": "The hybrid controller's legs finished against the waypoint spacing k (post hoc: "
                                "swept on the benchmark itself).",
    "beyond_pareto": "Every controller on the benchmark (notebook 08): control steps against average impassability, "
                     "marker area legs finished, small markers per seed, large the median, ringed on the front.",
    "beyond_fallback_sweep": "What the fallback switch's threshold trades over each path agent's validation legs: "
                             "legs finished, collision steps per leg and the tracker's share of the steps; starred "
                             "the chosen threshold.",
}


def _pattern(key: str) -> re.Pattern:
    text = re.escape(key)
    for name in ("algo", "profile", "seed"):
        text = text.replace(re.escape("{" + name + "}"), r"(?P<" + name + r">[A-Za-z0-9_@.-]+?)")
    return re.compile(f"^{text}$")


_PATTERNS = [(_pattern(k), v) for k, v in CAPTIONS.items()]


def caption(filename: str) -> str:
    """The caption of the figure ``filename`` (its stem is matched against :data:`CAPTIONS`), or ``""``."""
    stem = filename.rsplit("/", 1)[-1].rsplit(".", 1)[0]
    for pat, text in _PATTERNS:
        if pat.match(stem):
            return text
    return ""
