"""Suite files: the runs of a scenario regression suite and what they are judged by (docs/batch.md, "Suites").

A suite file is YAML read with the scenario loader's bounds and one-line errors (``scenarios.loader.parse_yaml_text``;
every user error is a ``ScenarioError``: file, key path, expected, found):

.. code-block:: yaml

    schema_version: 1
    name: smoke
    description: what it is for
    defaults: {detector: oracle, policy: baseline}   # merged under every runs entry
    runs:                                            # each entry is a matrix: scenarios x detectors x policies x seeds
      - scenarios: [cc_crossing_uav, cc_head_on_uav] # library names or YAML paths (relative: to the suite's folder)
        detectors: [oracle]
        detector_params: {}                          # keyword arguments of the detector's factory
        policies: [baseline]                         # passed to sim.loop.policies.make_policy unchanged
        policy_params: {}
        seeds: [null]                                # null: the scenario's own seed
        render: false                                # null (default): render unless the detector is the oracle
        overrides: {duration_s: 9.0, ego.camera.width_px: 320}   # dotted scenario keys (intruders[0].size_m)
    criteria:                                        # every run must meet every criterion
      - outcome in [clear, avoided, loss_of_well_clear]
      - min_separation_m >= 15
    tolerances:                                      # regression against a stored baseline, per metric
      min_separation_m: {abs: 2.0}                   # better: higher (the metric's default direction)
      first_alert_time_to_cpa_s: {rel: 0.1, better: higher}
      outcome: {}                                    # any more severe outcome
    report: {plots: true, video: false}
    comparable_on: []                                # extra RunInfo fields a baseline must match (see below)

A baseline result is comparable with a current one when they flew the same encounter: the same scenario content hash,
run and world seeds, detector and policy names, latency and DAA configuration. The detector and policy parameters,
package version and git revision are recorded with every result and reported beside a regression (they are what a
regression test is meant to catch); ``comparable_on`` adds any of them to the fields that must match.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from detector.errors import Described, ScenarioError, excerpt
from scenarios.loader import (
    load_scenario,
    parse_yaml_text,
    read_bounded_text,
    scenario_from_dict,
    scenario_to_dict,
)
from scenarios.schema import Scenario
from sim.batch.metrics import METRICS, severity

SUITE_SCHEMA_VERSION = 1
SUITES_DIR = Path(__file__).resolve().parents[2] / "scenarios" / "suites"

#: RunInfo fields that always decide comparability, and the ones a suite may add with ``comparable_on``.
IDENTITY_FIELDS = ("scenario_hash", "run_seed", "world_seed", "detector", "policy", "latency_frames", "daa_config")
OPTIONAL_IDENTITY_FIELDS = ("detector_params", "policy_params", "package_version", "git_revision")

_TOP_KEYS = ("schema_version", "name", "description", "defaults", "runs", "criteria", "tolerances", "report",
             "comparable_on")
_RUN_KEYS = ("scenario", "scenarios", "detector", "detectors", "detector_params", "policy", "policies",
             "policy_params", "seed", "seeds", "overrides", "latency_frames", "label", "render")
_OPERATORS = (">=", "<=", "==", "!=", ">", "<", "not in", "in")
_CRITERION = re.compile(r"^\s*([A-Za-z_][\w.]*)\s+(>=|<=|==|!=|>|<|not in|in)\s+(.+?)\s*$")


# ------------------------------------------------------------------------------------------------ types
@dataclass(frozen=True)
class RunSpec:
    """One run of a suite. ``scenario``: as written in the suite (library name or path); ``overrides``: dotted
    scenario keys → values applied to it; ``seed``: the run seed (the scenario's own when the suite gives none).
    ``base_dir``: the suite file's folder (relative scenario paths are looked up there first)."""

    scenario: str
    overrides: Mapping[str, object]
    detector: str
    detector_params: Mapping[str, object]
    policy: str
    policy_params: Mapping[str, object]
    seed: int
    latency_frames: int = 0
    label: str = ""
    render: bool | None = None
    base_dir: str = field(default="", compare=False)

    @property
    def run_id(self) -> str:
        """Stable id: ``[label.]<scenario>.<detector>.<policy>.s<seed>[+<overrides hash>]``. It leaves out the
        detector and policy parameters, so that a run whose parameters changed is compared with its baseline."""
        stem = Path(self.scenario).stem if ("/" in self.scenario or self.scenario.endswith(".yaml")) else self.scenario
        rid = f"{stem}.{self.detector}.{self.policy_label}.s{self.seed}"
        if self.overrides:
            text = json.dumps(dict(self.overrides), sort_keys=True, separators=(",", ":"), default=str)
            rid += "+" + hashlib.sha256(text.encode()).hexdigest()[:8]
        return f"{self.label}.{rid}" if self.label else rid

    @property
    def policy_label(self) -> str:
        """The policy's name, or for a trained model's path its folder's name (run ids and file names hold no
        path separators)."""
        from sim.loop.policies import is_model_path

        if not is_model_path(self.policy):
            return self.policy
        path = Path(self.policy)
        return path.parent.name if path.suffix == ".json" else path.name

    def load_scenario(self) -> Scenario:
        """The base scenario with ``overrides`` applied (validated by the scenario loader)."""
        return apply_overrides(_load_base(self.scenario, self.base_dir), self.overrides)

    def to_json(self) -> dict:
        return {"scenario": self.scenario, "overrides": dict(self.overrides), "detector": self.detector,
                "detector_params": dict(self.detector_params), "policy": self.policy,
                "policy_params": dict(self.policy_params), "seed": self.seed, "latency_frames": self.latency_frames,
                "label": self.label, "render": self.render, "base_dir": self.base_dir}

    @staticmethod
    def from_json(d: dict) -> RunSpec:
        return RunSpec(**d)


@dataclass(frozen=True)
class Criterion:
    """``metric op value`` (e.g. ``min_separation_m >= 15``); ``text`` as written. Outcomes compare by severity."""

    metric: str
    op: str
    value: object
    text: str

    def check(self, metrics: Mapping[str, object]) -> bool | None:
        """True (met), False (failed) or None (the metric does not apply to this run)."""
        if self.metric not in metrics:
            return None
        v = metrics[self.metric]
        if self.op in ("in", "not in"):
            inside = v in self.value  # type: ignore[operator]
            return inside if self.op == "in" else not inside
        if v is None:
            return self.op == "!="
        a, b = (severity(v), severity(self.value)) if METRICS[self.metric].kind == "outcome" else (v, self.value)
        return {">=": a >= b, "<=": a <= b, ">": a > b, "<": a < b, "==": a == b, "!=": a != b}[self.op]


@dataclass(frozen=True)
class Tolerance:
    """Allowed change of one metric against the baseline: ``abs_`` (metric units) and/or ``rel`` (fraction of the
    baseline value; the larger allowance wins); ``better``: "higher", "lower" or None (either way is a regression).
    An outcome regresses when its severity grows by more than ``abs_`` levels."""

    metric: str
    abs_: float = 0.0
    rel: float = 0.0
    better: str | None = None

    def regressed(self, base: object, current: object) -> bool:
        """Whether ``current`` is worse than ``base`` beyond the tolerance (None: "never", the worst end of a
        higher-is-better metric)."""
        if METRICS[self.metric].kind == "outcome":
            return severity(current) - severity(base) > self.abs_
        if base is None or current is None:
            if base is None and current is None:
                return False
            return (current is None) if self.better == "higher" else (base is None) if self.better == "lower" \
                else True
        allowed = max(self.abs_, self.rel * abs(base))
        if self.better == "higher":
            return current < base - allowed
        if self.better == "lower":
            return current > base + allowed
        return abs(current - base) > allowed


@dataclass(frozen=True)
class Suite:
    """A loaded suite file (module docstring). ``content_hash``: of the runs, criteria and tolerances (a results
    store is resumed only by the suite that started it)."""

    name: str
    description: str
    runs: tuple[RunSpec, ...]
    criteria: tuple[Criterion, ...]
    tolerances: tuple[Tolerance, ...]
    plots: bool
    video: bool
    comparable_on: tuple[str, ...]
    source: str

    @property
    def content_hash(self) -> str:
        text = json.dumps([[r.to_json() for r in self.runs], [c.text for c in self.criteria],
                           [dataclasses.astuple(t) for t in self.tolerances]], sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def with_policy(suite: Suite, policy: str) -> Suite:
    """``suite`` with every run flown by ``policy`` (a registered name, or a trained model's path, made absolute so
    that workers elsewhere find it) and no policy parameters (the suite's were its own policy's). Runs that
    differed only by their policy become one. The content hash changes with the runs, so a results store of the
    suite as written is never resumed by this one."""
    from sim.loop.policies import is_model_path

    if is_model_path(policy):
        policy = str(Path(policy).resolve())
    runs: dict[str, RunSpec] = {}
    for run in suite.runs:
        new = dataclasses.replace(run, policy=policy, policy_params={})
        runs.setdefault(new.run_id, new)
    return dataclasses.replace(suite, runs=tuple(runs.values()))


# ------------------------------------------------------------------------------------------------ loading
def suite_names() -> list[str]:
    """The library suites (scenarios/suites/*.yaml), sorted."""
    return sorted(p.stem for p in SUITES_DIR.glob("*.yaml"))


def resolve_file(name_or_path: str, library: Path, what: str, names: list[str]) -> Path:
    """A library name (no separator, no suffix) → ``library/NAME.yaml``, else the path; ScenarioError if missing."""
    path = Path(name_or_path)
    if "/" not in name_or_path and not path.suffix and (library / f"{name_or_path}.yaml").is_file():
        return library / f"{name_or_path}.yaml"
    if not path.is_file():
        close = difflib.get_close_matches(name_or_path, names, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ScenarioError(name_or_path, "(file)", f"a library {what} ({', '.join(names)}) or the path of an "
                            f"existing YAML file{hint}", Described("a directory" if path.is_dir() else "no such file"))
    return path


def load_suite(name_or_path: str) -> Suite:
    """Load a suite by library name (scenarios/suites/NAME.yaml) or path, validating every run (scenarios load with
    their overrides, detectors are registered, policies build), criterion and tolerance. ScenarioError on bad
    input."""
    path = resolve_file(str(name_or_path), SUITES_DIR, "suite", suite_names())
    source = str(path)
    data = parse_yaml_text(read_bounded_text(path, what="suite"), source, what="suite")
    return suite_from_dict(data, source, base_dir=str(path.parent))


def _known_keys(d: dict, known: tuple[str, ...], source: str, prefix: str, what: str) -> None:
    for key in d:
        if key not in known:
            close = difflib.get_close_matches(str(key), known, n=1, cutoff=0.5)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(source, f"{prefix}{excerpt(Described(str(key)), 40)}",
                                f"a known key of {what}: {', '.join(known)}{hint}",
                                Described(f"unknown key {excerpt(str(key))}"))


def _mapping(v: object, source: str, key: str) -> dict:
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise ScenarioError(source, key, "a mapping", v)
    return v


def check_schema_version(data: dict, source: str) -> None:
    if "schema_version" not in data:
        raise ScenarioError(source, "schema_version", f"schema_version: {SUITE_SCHEMA_VERSION} (required)",
                            Described("missing"))
    v = data["schema_version"]
    if isinstance(v, bool) or v != SUITE_SCHEMA_VERSION:
        raise ScenarioError(source, "schema_version", f"{SUITE_SCHEMA_VERSION} (the version this testbed reads)", v)


def suite_from_dict(data: object, source: str = "<dict>", *, base_dir: str = "") -> Suite:
    """Validate a parsed suite document (``load_suite``)."""
    if not isinstance(data, dict):
        raise ScenarioError(source, "(top level)", "a mapping of suite keys (schema_version, name, runs, ...)", data)
    _known_keys(data, _TOP_KEYS, source, "", "a suite")
    check_schema_version(data, source)
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name.strip() or not re.fullmatch(r"[\w.-]{1,100}", name):
        raise ScenarioError(source, "name", "a name of 1..100 letters, digits, '_', '-', '.'", name)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(source, "description", "a string", description)
    defaults = _mapping(data.get("defaults"), source, "defaults")
    _known_keys(defaults, _RUN_KEYS, source, "defaults.", "a run entry")
    entries = data.get("runs")
    if not isinstance(entries, list) or not entries:
        raise ScenarioError(source, "runs", "a non-empty list of run entries", Described("missing")
                            if entries is None else entries)
    runs: list[RunSpec] = []
    seen: dict[str, str] = {}
    for i, entry in enumerate(entries):
        key = f"runs[{i}]"
        entry = _mapping(entry, source, key)
        _known_keys(entry, _RUN_KEYS, source, f"{key}.", "a run entry")
        for spec in _expand(dict(defaults, **entry), source, key, base_dir):
            rid = spec.run_id
            if rid in seen:
                raise ScenarioError(source, key, f"runs with distinct ids (give one of them a 'label'; {seen[rid]} "
                                    f"has the same)", Described(f"run {rid!r} again"))
            seen[rid] = key
            runs.append(spec)
    criteria = tuple(parse_criterion(c, source, f"criteria[{j}]")
                     for j, c in enumerate(_list(data.get("criteria"), source, "criteria")))
    tolerances = tuple(parse_tolerance(m, t, source) for m, t in
                       _mapping(data.get("tolerances"), source, "tolerances").items())
    report = _mapping(data.get("report"), source, "report")
    _known_keys(report, ("plots", "video"), source, "report.", "report")
    for k in ("plots", "video"):
        if k in report and not isinstance(report[k], bool):
            raise ScenarioError(source, f"report.{k}", "true or false", report[k])
    comparable_on = tuple(_list(data.get("comparable_on"), source, "comparable_on"))
    for j, f in enumerate(comparable_on):
        if f not in OPTIONAL_IDENTITY_FIELDS:
            raise ScenarioError(source, f"comparable_on[{j}]", f"one of {', '.join(OPTIONAL_IDENTITY_FIELDS)}", f)
    return Suite(name=name, description=description, runs=tuple(runs), criteria=criteria, tolerances=tolerances,
                 plots=report.get("plots", True), video=report.get("video", False), comparable_on=comparable_on,
                 source=source)


def _list(v: object, source: str, key: str) -> list:
    if v is None:
        return []
    if not isinstance(v, list):
        raise ScenarioError(source, key, "a list", v)
    return v


def _one_or_many(entry: dict, one: str, many: str, source: str, key: str, default: object) -> tuple[list, str]:
    if one in entry and many in entry:
        raise ScenarioError(source, f"{key}.{many}", f"either '{one}' or '{many}', not both", entry[many])
    if many in entry:
        values = entry[many]
        if not isinstance(values, list) or not values:
            raise ScenarioError(source, f"{key}.{many}", "a non-empty list", values)
        return values, many
    if one in entry:
        return [entry[one]], one
    if default is _REQUIRED:
        raise ScenarioError(source, f"{key}.{one}", f"'{one}' or '{many}' (required)", Described("missing"))
    return [default], one


_REQUIRED = object()


def _load_base(name: str, base_dir: str) -> Scenario:
    if base_dir and ("/" in name or name.endswith((".yaml", ".yml"))) and not Path(name).is_absolute():
        candidate = Path(base_dir) / name
        if candidate.is_file():
            return load_scenario(candidate)
    return load_scenario(name)


def _expand(entry: dict, source: str, key: str, base_dir: str) -> list[RunSpec]:
    from detector.base import detector_names, make_detector
    from sim.batch import faults  # noqa: F401  (registers the fault-injection detector)
    from sim.loop.policies import make_policy

    scenarios, skey = _one_or_many(entry, "scenario", "scenarios", source, key, _REQUIRED)
    detectors, dkey = _one_or_many(entry, "detector", "detectors", source, key, "sw-carry")
    policies, pkey = _one_or_many(entry, "policy", "policies", source, key, "baseline")
    seeds, seed_key = _one_or_many(entry, "seed", "seeds", source, key, None)
    overrides = _mapping(entry.get("overrides"), source, f"{key}.overrides")
    det_params = _mapping(entry.get("detector_params"), source, f"{key}.detector_params")
    pol_params = _mapping(entry.get("policy_params"), source, f"{key}.policy_params")
    latency = entry.get("latency_frames", 0)
    if isinstance(latency, bool) or not isinstance(latency, int) or not 0 <= latency <= 300:
        raise ScenarioError(source, f"{key}.latency_frames", "an integer number of frames in 0..300", latency)
    label = entry.get("label", "")
    if not isinstance(label, str) or (label and not re.fullmatch(r"[\w-]{1,40}", label)):
        raise ScenarioError(source, f"{key}.label", "a label of 1..40 letters, digits, '_', '-'", label)
    render = entry.get("render")
    if render is not None and not isinstance(render, bool):
        raise ScenarioError(source, f"{key}.render", "true, false or null (render unless the detector is the oracle)",
                            render)
    loaded: dict[str, Scenario] = {}
    for j, name in enumerate(scenarios):
        where = f"{key}.{skey}" + (f"[{j}]" if skey.endswith("s") else "")
        if not isinstance(name, str) or not name:
            raise ScenarioError(source, where, "a library scenario name or a YAML path", name)
        try:
            base = _load_base(name, base_dir)
        except ScenarioError as e:
            if e.key_path == "(file)":
                raise ScenarioError(source, where, "a library scenario (see `uavtb scenarios`) or the path of an "
                                    "existing scenario file", Described(f"{excerpt(name)}: {e.found}")) from None
            raise
        try:
            loaded[name] = apply_overrides(base, overrides)
        except ScenarioError as e:
            raise ScenarioError(source, f"{key}.overrides ({name}: {e.key_path})", e.expected, e.found) from None
    for j, det in enumerate(detectors):
        where = f"{key}.{dkey}" + (f"[{j}]" if dkey.endswith("s") else "")
        if det not in detector_names():
            raise ScenarioError(source, where, f"one of {', '.join(detector_names())}", det)
        if not det.startswith("rtl"):  # the RTL detectors build the verilated core when made: checked when flown
            try:
                closer = getattr(make_detector(det, **det_params), "close", None)
                if callable(closer):
                    closer()
            except (TypeError, ValueError) as e:
                raise ScenarioError(source, f"{key}.detector_params", f"parameters of detector {det!r}",
                                    Described(excerpt(Described(str(e)), 200))) from None
    for j, pol in enumerate(policies):
        where = f"{key}.{pkey}" + (f"[{j}]" if pkey.endswith("s") else "")
        if not isinstance(pol, str):
            raise ScenarioError(source, where, "a policy name", pol)
        try:
            make_policy(pol, dict(pol_params))
        except (TypeError, ValueError, OSError) as e:
            raise ScenarioError(source, where, "a policy that sim.loop.policies.make_policy builds (with "
                                f"{key}.policy_params)", Described(excerpt(Described(str(e)), 200))) from None
    for j, seed in enumerate(seeds):
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63):
            raise ScenarioError(source, f"{key}.{seed_key}" + (f"[{j}]" if seed_key == "seeds" else ""),
                                "a seed in 0..2**63-1 or null (the scenario's)", seed)
    return [RunSpec(scenario=name, overrides=dict(overrides), detector=det, detector_params=dict(det_params),
                    policy=pol, policy_params=dict(pol_params),
                    seed=int(loaded[name].seed if seed is None else seed), latency_frames=latency, label=label,
                    render=render, base_dir=base_dir)
            for name, det, pol, seed in itertools.product(scenarios, detectors, policies, seeds)]


def parse_criterion(c: object, source: str, key: str) -> Criterion:
    """``"metric op value"`` → Criterion; ScenarioError on an unknown metric, operator or a value of the wrong kind."""
    if not isinstance(c, str):
        raise ScenarioError(source, key, "a criterion 'METRIC OP VALUE' (e.g. 'min_separation_m >= 15')", c)
    m = _CRITERION.match(c)
    if m is None:
        raise ScenarioError(source, key, f"a criterion 'METRIC OP VALUE' with OP one of {', '.join(_OPERATORS)}", c)
    metric, op, rhs = m.groups()
    check_metric(metric, source, key)
    value = parse_yaml_text(rhs, f"{source}: {key}", what="criterion value")
    kind = METRICS[metric].kind
    outcomes = [o for o in ("clear", "avoided", "loss_of_well_clear", "nmac", "collision", "crashed")]
    if op in ("in", "not in"):
        if not isinstance(value, list) or not value:
            raise ScenarioError(source, key, f"a non-empty list after '{op}'", Described(excerpt(rhs)))
        items = value
    else:
        items = [value]
    for v in items:
        if kind == "outcome":
            if v not in outcomes:
                raise ScenarioError(source, key, f"an outcome ({', '.join(outcomes)})", v)
        elif isinstance(v, bool) or not isinstance(v, int | float):
            raise ScenarioError(source, key, f"a number for {metric}", v)
    return Criterion(metric, op, tuple(value) if isinstance(value, list) else value, c)


def check_metric(metric: object, source: str, key: str) -> None:
    if metric not in METRICS:
        close = difflib.get_close_matches(str(metric), list(METRICS), n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ScenarioError(source, key, f"a metric of sim.batch.metrics.METRICS ({', '.join(METRICS)}){hint}",
                            metric)


def parse_tolerance(metric: object, t: object, source: str) -> Tolerance:
    key = f"tolerances.{excerpt(Described(str(metric)), 40)}"
    check_metric(metric, source, key)
    t = _mapping(t, source, key)
    _known_keys(t, ("abs", "rel", "better"), source, f"{key}.", "a tolerance")
    for k in ("abs", "rel"):
        v = t.get(k, 0.0)
        if isinstance(v, bool) or not isinstance(v, int | float) or not v >= 0:
            raise ScenarioError(source, f"{key}.{k}", "a number >= 0", v)
    better = t.get("better", METRICS[metric].better)
    if better not in ("higher", "lower", None):
        raise ScenarioError(source, f"{key}.better", "higher, lower or null (no direction)", better)
    return Tolerance(metric, float(t.get("abs", 0.0)), float(t.get("rel", 0.0)), better)


# ------------------------------------------------------------------------------------------------ overrides
_KEY_PART = re.compile(r"([A-Za-z_]\w*)((?:\[\d+\])*)")


def apply_overrides(base: Scenario, overrides: Mapping[str, object]) -> Scenario:
    """``base`` with dotted keys set (``duration_s``, ``ego.camera.width_px``, ``intruders[0].trajectory.encounter.
    speed_mps``), re-validated by ``scenario_from_dict``. ScenarioError naming the key when it does not exist or
    the value is out of range."""
    if not overrides:
        return base
    data = scenario_to_dict(base)
    data["schema_version"] = base.schema_version
    source = f"{base.source or base.name} (with overrides)"
    for dotted, value in overrides.items():
        node: object = data
        steps: list[object] = []
        for part in str(dotted).split("."):
            m = _KEY_PART.fullmatch(part)
            if m is None:
                raise ScenarioError(source, str(dotted), "a dotted key such as ego.camera.width_px or "
                                    "intruders[0].size_m", Described(excerpt(str(dotted))))
            steps.append(m.group(1))
            steps += [int(x) for x in re.findall(r"\[(\d+)\]", m.group(2))]
        for k, step in enumerate(steps):
            last = k == len(steps) - 1
            ok = (isinstance(node, dict) and isinstance(step, str) and step in node) or \
                 (isinstance(node, list) and isinstance(step, int) and step < len(node))
            if not ok:
                raise ScenarioError(source, str(dotted), "a key of the scenario (see docs: the scenario schema)",
                                    Described(f"no {step!r} there"))
            if last:
                node[step] = value  # type: ignore[index]
            else:
                node = node[step]  # type: ignore[index]
    return scenario_from_dict(data, source)
