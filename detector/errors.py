"""The project's one error hierarchy.

Every message names the input, what was expected and what was found. Layers import these from here
(``detector`` is the lowest layer that every other one may import).
"""

from __future__ import annotations

import reprlib

#: At most this many characters of a found value are quoted in a message.
EXCERPT_CHARS = 80
#: At most this many characters of a ``Described`` found value (the raiser's own words) are printed.
DESCRIPTION_CHARS = 240

# Bounded repr: a huge or self-similar value (a 50 MB string, a YAML alias bomb) is never expanded in full.
_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict, _REPR.maxset = 3, 6, 6, 6, 6
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = EXCERPT_CHARS
_CONTROL = {c: f"\\x{c:02x}" for c in range(32)} | {ord("\n"): "\\n", ord("\r"): "\\r", ord("\t"): "\\t"}


class Described(str):
    """A found value that is the raiser's description of what it found ("missing", "unknown key 'x'"): printed as
    is, not quoted; the raiser puts input text into it only through ``excerpt``."""


def excerpt(value: object, limit: int = EXCERPT_CHARS) -> str:
    """One-line, short text of ``value`` for a message: its repr (a ``Described`` as is), at most ``limit``
    characters (cut with "…"), control characters (newlines, tabs, ...) escaped, so that a message stays one line."""
    text = str(value) if isinstance(value, Described) else _REPR.repr(value)
    text = text.translate(_CONTROL)
    return text if len(text) <= limit else text[: limit - 1] + "…"


class UavtbError(Exception):
    """Base of every error this project raises on purpose (user errors, missing tools, build failures)."""


class ScenarioError(UavtbError, ValueError):
    """A scenario file is malformed: names the file, the key path, the expected and the found value."""

    def __init__(self, source: str, key_path: str, expected: str, found: object):
        self.source = source
        self.key_path = key_path
        self.expected = expected
        self.found = found
        shown = excerpt(found, DESCRIPTION_CHARS if isinstance(found, Described) else EXCERPT_CHARS)
        super().__init__(f"{source}: {key_path}: expected {expected}, found {shown}".translate(_CONTROL))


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
