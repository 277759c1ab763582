"""The world zoo (issue 12/24): worlds drawn over the whole space of DESIGN §10, and the sweep
that simulates and localizes them (make bench BENCH=worlds, the make test regression)."""
