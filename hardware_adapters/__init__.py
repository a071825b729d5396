"""Device interfaces (arm, hand, camera) and their implementations.

This package never imports :mod:`service`; the application uses it, not the other
way round. ``robots`` holds arm kinematics shared by simulated and real arms,
``sim`` the simulated backend.
"""
