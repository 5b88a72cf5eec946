"""A frozen copy of proact.control's SSA as of commit ed3b714 (before the tick optimisation):
base.py, safety_index.py, ssa.py unchanged except that they import each other. Only
benchmarks/bench_safety_filter.py uses it, to time the old tick beside the new one in one run."""
