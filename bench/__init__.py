"""uav-mj's speed measures: `python -m bench [--quick]`.

Each measure is one function registered with `@measure(ID, target)` in `bench/measures.py`; it prints as
`ID value target` followed by a `#` line explaining what was compared. Timings live here, never in the tests.
"""
