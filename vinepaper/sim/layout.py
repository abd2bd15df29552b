"""The sizes, limits and codes that several parts share, declared once: the compiled kernels, the MDP, the
environments, the metrics and the agents all import them from here (sources: ``docs/model.md``)."""

from __future__ import annotations

import math

RESOLUTION = 0.1  # [m] per map cell (paper Sec. 4; docs/model.md#aerial-map)
WINDOW = 20  # [cells] side of the local window (eq. 4; docs/model.md#local-window)
WINDOW_CENTER = 10  # window index of the robot's cell: offsets -10..+9
HITBOX = 5  # [cells] side of the contact hitbox, centred on the robot's cell (eq. 13; docs/model.md#hitbox)
COLLISION_CELLS = 5  # hitbox cells exactly at 1.0 that make a collision (docs/model.md#collision)
OBS_KIN = 7  # kinematic/navigation part of the observation (eq. 5)
OBS_DIM = OBS_KIN + WINDOW * WINDOW  # 407 (eq. 6)
ACTION_DIM = 4  # torques of the FL, FR, RL, RR motors (eq. 7)
ACTION_LIMIT = 10.0  # [N m] motor torque limit: actions are clipped to +-ACTION_LIMIT (eq. 7)

#: Episode-end reasons (docs/model.md#episode-end); index 0 means the episode goes on. The kernels write the index.
REASONS = ("none", "goal", "collision", "off_map", "entrapment", "step_limit", "non_finite")
NONE, GOAL, COLLISION, OFF_MAP, ENTRAPMENT, STEP_LIMIT, NON_FINITE = range(len(REASONS))

#: Names of the reward terms (R = r_fin + r_progress + r_heading - r_speed, eq. 8).
REWARD_TERMS = ("r_fin", "r_progress", "r_heading", "r_speed")
#: What a transition reports per robot and step, in the kernels' column order: the reward terms, then the hitbox
#: mean, the safe speed and the goal distance.
STEP_TERMS = (*REWARD_TERMS, "t_diff", "v_safe", "distance")

#: The test protocol (docs/model.md#test-protocol), which the benchmark's legs follow too (docs/model.md#benchmark):
#: every route starts at rest with this heading, and a whole route is cut after this many control steps.
TEST_HEADING = math.pi / 2  # [rad]
TEST_MAX_STEPS = 2000  # [steps]
