"""The public path of :mod:`sb3_rd2.rd2.demonstrations`, the core's demonstrations module.

Zoo configs and saved runs name the callback ``sb3_rd2.demonstrations.DemonstrationCallback``; this module keeps
that path.
"""

from sb3_rd2.rd2.demonstrations import DemonstrationCallback, DemonstrationSummary, Demonstrator, add_demonstrations

__all__ = ["DemonstrationCallback", "DemonstrationSummary", "Demonstrator", "add_demonstrations"]
