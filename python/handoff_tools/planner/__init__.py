"""The agentic planner (paper Fig. 3): instruction -> atomic tasks -> 10-D commands.

reasoner (grammar + LLM fallback) -> perception (head RGB-D camera, detector, back-projection
into the pelvis frame) -> waypoint tracker (vx, vy, wz) and skill selector (z, pL, pR).
See docs/planner.md.
"""
