"""`handoff log summary|plot`: what a runtime log says about timing, drops and faults.

The physics-side decoding (states, commands, tick timings, safety events, the
commanded-vs-realized series) is sim/report.py's; this package adds the per-message
timing pass (tick sequences, logger timestamps) and the command line.
"""

from handoff_tools.log.summary import LogTiming, plot_log, read_timing, summarize_log

__all__ = ["LogTiming", "plot_log", "read_timing", "summarize_log"]
