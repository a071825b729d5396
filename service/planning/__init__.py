"""Pure planning functions: neighbours and MPV, grasp feasibility, the world-model
builder, the grasp sequence planner (Algorithm 1), the stiffness decision tree and
the finger position planner. numpy/OpenCV in, domain types out; no I/O.
"""
