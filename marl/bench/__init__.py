"""
Experiment grids at scale: profiles expanded into runs (``marl bench``), run on local processes or Ray tasks,
and their report (``marl report``).
"""

from marl.bench.backends import run_tasks
from marl.bench.plan import Plan, RunSpec, expand, load_plan
from marl.bench.profile import Profile, load_profile

__all__ = ["Plan", "Profile", "RunSpec", "expand", "load_plan", "load_profile", "run_tasks"]
