"""graspstrat: environment-aware grasp strategy planning for cluttered bins."""

__version__ = "0.1.0"
