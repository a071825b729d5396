"""Errors raised by device adapters.

::

    AdapterError
    ├── UnknownAdapter     a name that is not registered (lists the valid ones)
    ├── CameraError        no frame could be captured
    ├── ArmError
    │   ├── UnreachablePose     no IK solution within joint limits
    │   └── MotionError         no collision-free motion found / motion aborted
    └── HandError
        └── HandTimeout          the hand did not finish a command in time
"""

from __future__ import annotations


class AdapterError(Exception):
    """Base of every adapter error."""


class UnknownAdapter(AdapterError, LookupError):
    def __init__(self, kind: str, name: str, valid: list[str]) -> None:
        self.kind, self.name, self.valid = kind, name, valid
        super().__init__(f"unknown {kind} adapter {name!r}; valid: {', '.join(sorted(valid))}")


class CameraError(AdapterError):
    pass


class ArmError(AdapterError):
    pass


class UnreachablePose(ArmError):
    pass


class MotionError(ArmError):
    pass


class HandError(AdapterError):
    pass


class HandTimeout(HandError):
    pass
