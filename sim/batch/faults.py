"""``fault``: a detector for testing the batch runner's error handling (docs/batch.md, "Errors").

It is a real registered detector (``detector.base.register_detector``) that delegates every frame to another
registered detector (``inner``, default ``oracle``) and raises ``InjectedFault`` at camera frame ``fail_at_frame``,
so that a suite can make one of its runs crash inside the closed loop (the worker's real ``LoopRunner``), and the
tests can check that the crash becomes an error row and the other runs finish. Registered when ``sim.batch`` suites
or the batch workers are loaded; not a detector to fly.
"""

from __future__ import annotations

from detector.base import make_detector, register_detector


class InjectedFault(RuntimeError):
    """The failure ``FaultDetector`` raises on purpose."""


class FaultDetector:
    """Delegates to ``inner`` (a registered detector name, built with ``inner_params``) and raises ``InjectedFault``
    when given the frame whose index is ``fail_at_frame`` (>= 0)."""

    name = "fault"

    def __init__(self, fail_at_frame: int = 40, inner: str = "oracle", inner_params: dict | None = None):
        if isinstance(fail_at_frame, bool) or not isinstance(fail_at_frame, int) or fail_at_frame < 0:
            raise ValueError(f"fault: fail_at_frame: expected an integer frame index >= 0, found {fail_at_frame!r}")
        if inner == "fault":
            raise ValueError("fault: inner: expected a detector other than 'fault', found 'fault'")
        self.fail_at_frame = fail_at_frame
        self.inner = make_detector(inner, **dict(inner_params or {}))
        self.is_oracle = getattr(self.inner, "is_oracle", False)

    def reset(self) -> None:
        self.inner.reset()

    def process(self, frame, motion):
        if getattr(frame, "index", None) == self.fail_at_frame:
            raise InjectedFault(f"fault: injected failure at frame {self.fail_at_frame}")
        return self.inner.process(frame, motion)

    def close(self) -> None:
        closer = getattr(self.inner, "close", None)
        if callable(closer):
            closer()


register_detector("fault", "sim.batch.faults:FaultDetector")
