"""The pieces of ``python -m baselines.compare``: scenarios, jobs, report and figures."""
