"""Planning and execution (docs/architecture.md §8): operators as data, the closed-loop episode,
the tracker of confirmed states and stalls, plans and the planner, the identify-then-act policy,
paired scores, the report and figures, and the run of ``contactbench execute``."""
