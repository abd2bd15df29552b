"""From result files to the paper's tables, figures and findings: the paper's numbers, Table 1, curves, rliable
statistics, tables and plots. Reads files; never imports the experiments, the agents or torch
(docs/architecture.md)."""
