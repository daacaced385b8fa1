"""Experiments: benchmark suites, resumable runs, paired statistics, OMPL logs and the report."""
