"""The closed loop: tracker, avoidance policies, loop runner and detect-and-avoid scoring (docs/loop.md).

``detector/`` never imports this package; it uses detectors through their protocol only.
"""
