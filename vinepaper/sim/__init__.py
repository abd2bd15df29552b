"""The simulation: the four-track robot, the passability map, the MDP as batched pure functions, the gymnasium
environment, the scenarios, route metrics and the record of a rollout. Imports nothing above it and never torch
(docs/architecture.md)."""
