"""The project's one error hierarchy.

Every message names the input, what was expected and what was found. Layers import these from here
(``detector`` is the lowest layer that every other one may import).
"""

from __future__ import annotations


class UavtbError(Exception):
    """Base of every error this project raises on purpose (user errors, missing tools, build failures)."""


class ScenarioError(UavtbError, ValueError):
    """A scenario file is malformed: names the file, the key path, the expected and the found value."""

    def __init__(self, source: str, key_path: str, expected: str, found: object):
        self.source = source
        self.key_path = key_path
        self.expected = expected
        self.found = found
        super().__init__(f"{source}: {key_path}: expected {expected}, found {found!r}")


class RecordingError(UavtbError, ValueError):
    """A recording folder is missing a file or holds a malformed one."""


class DependencyMissing(UavtbError, RuntimeError):
    """A tool or library the requested feature needs is not installed; the message names the fix."""


class RenderBackendError(UavtbError, RuntimeError):
    """No OpenGL backend could create an offscreen context; the message names the fix."""


class RtlBuildError(UavtbError, RuntimeError):
    """Verilating or compiling the RTL core failed; ``tool_output`` holds what the tools printed."""

    def __init__(self, message: str, tool_output: str = ""):
        self.tool_output = tool_output
        super().__init__(message if not tool_output else f"{message}\n--- tool output ---\n{tool_output}")
