"""Running things: training one agent per seed, the episode loop and the test protocol, the pretrained policies,
the results pipeline and the command line. The one room that may import every other (docs/architecture.md)."""
