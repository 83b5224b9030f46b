"""Load scenario YAML files into the frozen dataclasses of ``scenarios/schema.py``.

The mapping is generic: the loader walks the dataclass fields and their type hints (nested dataclasses, enums by
value, ``X | None``, fixed-length tuples such as ``tuple[float, float, float]`` and variable ones such as
``tuple[Waypoint, ...]``), so a field added to the schema is loadable without touching this file. The range of
every field and the rules across fields (rates dividing the physics rate, altitudes, ...) are the schema's
(``scenarios.schema.RULES``, ``check_scenario``).

YAML is read by a ``yaml.SafeLoader`` subclass (plain data only) that also reads the YAML 1.2 exponent form of a
number (``1e9``, which YAML 1.1 reads as a string), rejects a key given twice, and bounds the input: at most
``MAX_SCENARIO_BYTES`` bytes (checked before parsing), ``MAX_YAML_DEPTH`` levels of nesting and ``MAX_YAML_NODES``
nodes with every alias expanded (an "alias bomb" is refused before it is built).

Every user error raises ``detector.errors.ScenarioError`` with one message naming the file, the key path
(``intruders[1].trajectory.encounter.speed_mps``), what was expected and what was found (at most a short excerpt
of it, ``detector.errors.excerpt``).
"""

from __future__ import annotations

import dataclasses
import difflib
import enum
import math
import re
import types
import typing
from functools import cache
from pathlib import Path

import yaml

from detector.errors import Described, ScenarioError, excerpt
from scenarios import schema
from scenarios.schema import SCHEMA_VERSION, Scenario

LIBRARY_DIR = Path(__file__).resolve().parent / "library"

#: Largest scenario file read, bytes (the library's are about 3 kB).
MAX_SCENARIO_BYTES = 1 << 20
#: Deepest nesting of YAML collections (a scenario needs about 6).
MAX_YAML_DEPTH = 32
#: Most YAML nodes in a document, every alias counted as the nodes it stands for.
MAX_YAML_NODES = 100_000

# Keys that exist on the dataclasses but are set by the loader, never by the file.
_LOADER_ONLY_FIELDS = {(Scenario, "source")}


_Text = Described  # a found value printed as is (ScenarioError quotes any other found value as a repr excerpt)


# ------------------------------------------------------------------------------------------------ conversion
def _describe(tp) -> str:
    """Human wording of a type hint, for 'expected ...'."""
    origin = typing.get_origin(tp)
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return "one of " + ", ".join(repr(m.value) for m in tp)
    if dataclasses.is_dataclass(tp):
        return f"a mapping ({tp.__name__})"
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return " or ".join(_describe(a) for a in args) + " or null"
    if origin is tuple:
        args = typing.get_args(tp)
        item = (f"{args[0].__name__} mappings" if dataclasses.is_dataclass(args[0])
                else _describe(args[0]).removeprefix("a ").removeprefix("an ") + "s")
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {item}"
        return f"a list of {len(args)} {item}"
    return str(tp)


def _found(value) -> object:
    """What was found, short: the value for scalars, its YAML type for containers."""
    if isinstance(value, dict):
        return _Text(f"a mapping with keys {sorted(map(str, value))}")
    if isinstance(value, list):
        return _Text(f"a list of {len(value)} items {excerpt(value)}")
    if value is None:
        return _Text("null (an empty value)")
    return value


@cache
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _convert(value, tp, path: str, source: str):
    """Convert a YAML value to type hint ``tp``; raises ScenarioError at ``path``."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        non_none = [a for a in args if a is not type(None)]
        if len(non_none) == 1:
            try:
                return _convert(value, non_none[0], path, source)
            except ScenarioError as e:
                if type(None) in args and e.expected == _describe(non_none[0]):
                    raise ScenarioError(source, path, _describe(tp), e.found) from None
                raise
        raise TypeError(f"scenario schema: unsupported union {tp} at {path}")
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ScenarioError(source, path, _describe(tp), _found(value))
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(source, path, _describe(tp), _found(value))
        if isinstance(value, float) and not value.is_integer():
            raise ScenarioError(source, path, _describe(tp), value)
        return int(value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(source, path, _describe(tp), _found(value))
        if math.isnan(value):
            raise ScenarioError(source, path, "a number", value)
        return float(value)  # +-inf: left to the field's range (only full_well_e takes .inf)
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(source, path, _describe(tp), _found(value))
        return value
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        for member in tp:
            if value == member.value:
                return member
        raise ScenarioError(source, path, _describe(tp), _found(value))
    if dataclasses.is_dataclass(tp):
        return _build(tp, value, path, source)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            raise ScenarioError(source, path, _describe(tp), _found(value))
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{path}[{i}]", source) for i, v in enumerate(value))
        if len(value) != len(args):
            raise ScenarioError(source, path, _describe(tp), _found(value))
        return tuple(_convert(v, a, f"{path}[{i}]", source) for i, (v, a) in enumerate(zip(value, args, strict=True)))
    raise TypeError(f"scenario schema: unsupported type {tp} at {path}")


def _build(cls, value, path: str, source: str):
    """Build dataclass ``cls`` from a YAML mapping, checking keys, types and ranges."""
    if not isinstance(value, dict):
        raise ScenarioError(source, path or "(top level)", _describe(cls), _found(value))
    hints = _hints(cls)
    fields = [f for f in dataclasses.fields(cls) if (cls, f.name) not in _LOADER_ONLY_FIELDS]
    known = [f.name for f in fields]
    prefix = f"{path}." if path else ""
    for key in value:
        if key not in known:
            name = str(key)
            close = difflib.get_close_matches(name, known, n=1, cutoff=0.5) if len(name) <= 100 else []
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            shown = excerpt(_Text(name), 40)  # one line, short: the key is input
            raise ScenarioError(source, f"{prefix}{shown}", f"a known key of {cls.__name__}: {', '.join(known)}{hint}",
                                _Text(f"unknown key {excerpt(name)}"))
    kwargs = {}
    for f in fields:
        key_path = f"{prefix}{f.name}"
        if f.name not in value:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ScenarioError(source, key_path, f"{_describe(hints[f.name])} (required)", _Text("missing"))
            continue
        v = _convert(value[f.name], hints[f.name], key_path, source)
        schema.check_value(cls, f.name, v, source, key_path)
        kwargs[f.name] = v
    _check_object(cls, kwargs, value, prefix, source)
    return cls(**kwargs)


def _check_object(cls, kw: dict, raw: dict, prefix: str, source: str) -> None:
    """Consistency rules inside one object (fields that depend on each other)."""
    if cls is schema.TrajectorySpec:
        t = kw["type"]
        need = {schema.TrajectoryType.ENCOUNTER: "encounter", schema.TrajectoryType.WAYPOINTS: "waypoints",
                schema.TrajectoryType.WANDER: "wander"}[t]
        if not kw.get(need):
            raise ScenarioError(source, f"{prefix}{need}", f"an '{need}' entry for type {t.value!r}",
                                _Text("missing"))
        for other in ("encounter", "waypoints", "wander"):
            if other != need and raw.get(other) not in (None, [], {}):  # empty = the default, as written back
                raise ScenarioError(source, f"{prefix}{other}", f"no '{other}' entry for type {t.value!r} "
                                    f"(only '{need}')", _found(raw[other]))
    if cls is schema.TrajectorySpec and kw["type"] is schema.TrajectoryType.WAYPOINTS:
        times = [w.t_s for w in kw["waypoints"]]
        if len(times) < 2:
            raise ScenarioError(source, f"{prefix}waypoints", "at least 2 waypoints", _Text(f"{len(times)}"))
        for i in range(1, len(times)):
            if not times[i] > times[i - 1]:
                raise ScenarioError(source, f"{prefix}waypoints[{i}].t_s",
                                    f"a time after the previous waypoint's ({times[i - 1]} s)", times[i])
    if cls is schema.EgoConfig and "path" in kw:
        times = [sp.t_s for sp in kw["path"]]
        if times[0] != 0.0:
            raise ScenarioError(source, f"{prefix}path[0].t_s", "0 (the first set-point starts the flight)",
                                times[0])
        for i in range(1, len(times)):
            if not times[i] > times[i - 1]:
                raise ScenarioError(source, f"{prefix}path[{i}].t_s",
                                    f"a time after the previous set-point's ({times[i - 1]} s)", times[i])
    if cls is schema.IntruderSpec:
        if kw.get("count", 1) > 1 and kw.get("kind") != "bird":
            raise ScenarioError(source, f"{prefix}count", "1 for a 'uav' intruder (flocks are birds)",
                                raw["count"])


class _InputLimit(yaml.MarkedYAMLError):
    """A document over one of the loader's bounds (depth, expanded node count)."""

    def __init__(self, expected: str, found: str, mark):
        super().__init__(problem=found, problem_mark=mark)
        self.expected = expected


# YAML 1.2's number form with an exponent and no dot, or a dot and an exponent without a sign (1e9, 1.0e9, 2E-3),
# which YAML 1.1 (PyYAML) reads as strings; the forms YAML 1.1 reads already are matched by its own resolver first.
_EXPONENT_FLOAT = re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)[eE][-+]?[0-9]+$")


class _ScenarioYamlLoader(yaml.SafeLoader):
    """yaml.SafeLoader (same safety: plain data only) that reads ``1e9`` as a number, rejects a key given twice in
    one mapping (which yaml.safe_load would silently resolve to the last value), and refuses documents nested
    deeper than MAX_YAML_DEPTH or holding more than MAX_YAML_NODES nodes with aliases expanded."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        # Each level of nesting is one level of Python recursion here: bound it before Python's own limit.
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _InputLimit(f"YAML nested at most {MAX_YAML_DEPTH} levels deep",
                                  f"deeper nesting (more than {MAX_YAML_DEPTH} levels)", self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def get_single_node(self):
        node = super().get_single_node()
        if node is not None:
            _check_expanded_size(node)
        return node

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, str) and key in seen:
                raise yaml.constructor.ConstructorError(
                    f"in the mapping starting on line {node.start_mark.line + 1}", node.start_mark,
                    f"key {excerpt(key, 40)} given twice (first on line {seen[key] + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


for _first in "-+.0123456789":
    _ScenarioYamlLoader.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT_FLOAT, [_first])


def _check_expanded_size(root: yaml.Node) -> None:
    """Raise _InputLimit when the document under ``root``, every alias expanded, has more than MAX_YAML_NODES nodes,
    is nested deeper than MAX_YAML_DEPTH, or has an alias inside its own anchor. Aliases share nodes: each node is
    measured once (its expanded size and height), so a bomb costs no more than its text."""
    measured: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded size, height)
    open_ids: set[int] = set()

    def too_deep(node: yaml.Node) -> _InputLimit:
        return _InputLimit(f"YAML nested at most {MAX_YAML_DEPTH} levels deep (aliases expanded)",
                           f"deeper nesting (more than {MAX_YAML_DEPTH} levels)", node.start_mark)

    def measure(node: yaml.Node, depth: int) -> tuple[int, int]:
        key = id(node)
        if key in measured:
            size, height = measured[key]
            if depth + height - 1 > MAX_YAML_DEPTH:
                raise too_deep(node)
            return size, height
        if key in open_ids:
            raise _InputLimit("aliases that refer to an earlier, complete anchor", "an alias inside its own anchor",
                              node.start_mark)
        if depth > MAX_YAML_DEPTH:
            raise too_deep(node)
        children = (node.value if isinstance(node, yaml.SequenceNode) else
                    [n for kv in node.value for n in kv] if isinstance(node, yaml.MappingNode) else [])
        open_ids.add(key)
        parts = [measure(child, depth + 1) for child in children]
        open_ids.discard(key)
        size = min(1 + sum(s for s, _ in parts), MAX_YAML_NODES + 1)  # capped: the sums stay small for a bomb
        if size > MAX_YAML_NODES:
            raise _InputLimit(f"a document of at most {MAX_YAML_NODES} YAML nodes (aliases expanded)",
                              f"more than {MAX_YAML_NODES} nodes", node.start_mark)
        measured[key] = (size, 1 + max((h for _, h in parts), default=0))
        return measured[key]

    measure(root, 1)


# ------------------------------------------------------------------------------------------------ public API
def scenario_from_dict(data: object, source: str = "<dict>") -> Scenario:
    """Validate a parsed YAML document (a dict) into a Scenario. ``source`` names it in messages."""
    if not isinstance(data, dict):
        raise ScenarioError(source, "(top level)", "a mapping of scenario keys (name, duration_s, ego, ...)",
                            _found(data))
    if "schema_version" not in data:
        raise ScenarioError(source, "schema_version", f"schema_version: {SCHEMA_VERSION} (required, first key)",
                            _Text("missing"))
    version = data["schema_version"]
    if isinstance(version, bool) or version != SCHEMA_VERSION:
        raise ScenarioError(source, "schema_version", f"{SCHEMA_VERSION} (the version this testbed reads)",
                            _found(version))
    sc = _build(Scenario, data, "", source)
    schema.check_scenario(sc, source)
    return dataclasses.replace(sc, source=source)


def parse_yaml_text(text: str, source: str = "<string>", *, what: str = "scenario") -> object:
    """Parse YAML text with the loader's bounds (at most MAX_SCENARIO_BYTES, MAX_YAML_DEPTH, MAX_YAML_NODES; no key
    twice; ``1e9`` a number) into plain data. ``what`` names the document in messages ("scenario", "suite", ...).
    Raises ScenarioError (source, line and column, expected, found). Suite and sweep files are read through it."""
    n_bytes = len(text.encode("utf-8", errors="surrogatepass"))
    if n_bytes > MAX_SCENARIO_BYTES:
        raise ScenarioError(source, "(file)", f"a {what} of at most {MAX_SCENARIO_BYTES} bytes",
                            _Text(f"{n_bytes} bytes"))
    try:
        return yaml.load(text, Loader=_ScenarioYamlLoader)  # noqa: S506 (a SafeLoader subclass)
    except _InputLimit as e:
        mark = e.problem_mark
        raise ScenarioError(source, f"line {mark.line + 1}, column {mark.column + 1}", e.expected,
                            _Text(e.problem)) from None
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "(YAML)"
        problem = excerpt(_Text(" ".join(str(x) for x in (e.context, e.problem) if x)), 160)
        raise ScenarioError(source, where, "valid YAML", _Text(f"a syntax error: {problem}")) from None
    except yaml.YAMLError as e:
        raise ScenarioError(source, "(YAML)", "valid YAML", _Text(f"an error: {excerpt(_Text(e), 160)}")) from None


def read_bounded_text(path: Path, *, what: str = "scenario") -> str:
    """The UTF-8 text of ``path``, read only up to MAX_SCENARIO_BYTES (+1, to refuse a larger file before anything
    is parsed). Raises ScenarioError naming the file."""
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_SCENARIO_BYTES + 1)  # never more: the size is checked before anything is parsed
        if len(raw) > MAX_SCENARIO_BYTES:
            raise ScenarioError(str(path), "(file)", f"a {what} file of at most {MAX_SCENARIO_BYTES} bytes",
                                _Text(f"{path.stat().st_size} bytes"))
        return raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(str(path), "(file)", "a readable UTF-8 text file", _Text(str(e))) from None


def parse_scenario_text(text: str, source: str = "<string>", *, default_name: str = "") -> Scenario:
    """Parse and validate YAML text (at most MAX_SCENARIO_BYTES). ``default_name`` is used when the document has
    no ``name``."""
    data = parse_yaml_text(text, source)
    if isinstance(data, dict) and "name" not in data and default_name:
        data = {**data, "name": default_name}
    return scenario_from_dict(data, source)


def library_names() -> list[str]:
    """Names of the library scenarios (the YAML files in scenarios/library), sorted."""
    return sorted(p.stem for p in LIBRARY_DIR.glob("*.yaml"))


def library_path(name: str) -> Path:
    """Path of library scenario ``name``."""
    return LIBRARY_DIR / f"{name}.yaml"


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a scenario by library name (``crossing_uav``) or by path to a YAML file.

    A name without a path separator or suffix is looked up in the library first. Raises ScenarioError (file, key
    path, expected, found) for a missing file, a YAML syntax error or any schema violation.
    """
    text_name = str(name_or_path)
    path = Path(name_or_path)
    is_plain_name = isinstance(name_or_path, str) and "/" not in text_name and not path.suffix
    if is_plain_name and library_path(text_name).is_file():
        path = library_path(text_name)
    if not path.is_file():
        names = library_names()
        close = difflib.get_close_matches(text_name, names, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ScenarioError(text_name, "(file)", f"a library scenario ({', '.join(names)}) or the path of an "
                            f"existing YAML file{hint}",
                            _Text("a directory" if path.is_dir() else "no such file"))
    text = read_bounded_text(path)
    return parse_scenario_text(text, str(path), default_name=path.stem)


def scenario_to_dict(obj) -> object:
    """The inverse mapping: a Scenario (or any schema dataclass) as plain YAML/JSON data (enums by value, tuples as
    lists). ``scenario_from_dict(scenario_to_dict(s))`` equals ``s`` up to ``source``."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: scenario_to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if (type(obj), f.name) not in _LOADER_ONLY_FIELDS}
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, tuple | list):
        return [scenario_to_dict(v) for v in obj]
    return obj


def override_duration(scenario: Scenario, seconds: float | None) -> Scenario:
    """A copy of ``scenario`` that runs ``seconds`` long (None: unchanged). Raises ScenarioError when out of range."""
    if seconds is None:
        return scenario
    schema.check_value(Scenario, "duration_s", seconds, "--seconds", "duration_s")
    return dataclasses.replace(scenario, duration_s=float(seconds))
