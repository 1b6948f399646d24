"""Study files: the study spec, its parsing and validation, and the expansion into swept values.

study TOML -> Study (base scenario, parameters) -> values of every point -> scenario dicts
"""

from __future__ import annotations

import copy
import itertools
import math
import re
import zlib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from flexarm_pin.config.files import (
    COGGING_KEYS,
    FRICTION_KEYS,
    INPUT_KEYS,
    STEPPING_KEYS,
    SimulationSettings,
    read_scenario,
    read_toml,
    with_arm_file,
)
from flexarm_pin.errors import ConfigError
from flexarm_pin.studies.sweep.arm_keys import check_arm_key, set_arm_value
from flexarm_pin.studies.sweep.common import check_table, choice, one_line
from flexarm_pin.studies.sweep.keys import CONTROL_KEYS, PAPER_KEYS
from flexarm_pin.studies.sweep.signal_metrics import parse_metrics

if TYPE_CHECKING:
    from flexarm_pin.studies.sweep.points import PointSpec

RUNS = ("simulate", "paper")
SAMPLES = ("grid", "random")
DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "lognormal": ("median", "sigma"),
    "choice": ("values",),
}
STUDY_KEYS = {"name", "run", "scenario", "case", "sample", "samples", "seed", "save_runs", "metrics", "controller", "check"}
INTEGER_KEYS = {"segments", "cogging_poles", "elbow", "degree", "max_evaluations", "order", "counts_per_rev", "link", "motor"}
PATH_KEYS = {("arm", "urdf"), ("input", "torque_table"), ("input", "motor_angles")}
LIST_KEYS = ("kp", "kd", "kd_pd", "theta_ref", "cogging_coefficients", "theta", "rates")  # varied one item at a time
# scenario sections a run of the study does not read, with why: a ValueError "not supported in studies"
UNSUPPORTED = {
    "simulate": {},
    "paper": {
        "input": "the paper's pipeline computes its own torques",
        "initial": "the paper's pipeline starts straight along +x, at rest",
    },
}
_KEY_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


@dataclass(frozen=True)
class Parameter:
    """One swept scenario key: a list of values (grid) or a distribution (random)."""

    key: str  # dotted scenario key, e.g. "arm.links[1].segments"
    values: tuple | None = None  # grid, or the choices of distribution "choice"
    distribution: str | None = None  # random: one of DISTRIBUTIONS
    arguments: tuple[tuple[str, float], ...] = ()  # the distribution's parameters

    @property
    def integer(self) -> bool:
        return _leaf(self.key) in INTEGER_KEYS

    def sample(self, n: int, seed: int) -> list:
        """n seeded draws, (n,); the stream depends only on the seed and the key (a prefix of n + 1 draws is n)."""
        rng = np.random.default_rng([seed, zlib.crc32(self.key.encode())])
        a = dict(self.arguments)
        if self.distribution == "choice":
            choices = self.values or ()
            idx = rng.integers(0, len(choices), size=n)
            return [choices[i] for i in idx]
        if self.distribution == "uniform":
            x = rng.uniform(a["low"], a["high"], size=n)
        elif self.distribution == "normal":
            x = rng.normal(a["mean"], a["std"], size=n)
        else:
            x = a["median"] * np.exp(rng.normal(0.0, a["sigma"], size=n))
        return [int(round(v)) for v in x] if self.integer else [float(v) for v in x]


@dataclass(frozen=True, eq=False)
class Point:
    """One point of a study: the swept values and its resolved inputs (or why they are invalid)."""

    index: int  # position in the study, from 0
    values: dict  # swept key -> value
    key: str  # hash of the resolved inputs (of the raw scenario if it does not resolve)
    spec: PointSpec | None  # None if the point's scenario is invalid
    error: str | None = None  # why it is invalid


@dataclass(frozen=True, eq=False)
class Study:
    """A parsed study file; ``points()`` expands it."""

    name: str
    run: str  # "simulate" | "paper"
    base: dict  # scenario dict, paths absolute
    parameters: tuple[Parameter, ...]
    sample: str = "grid"
    samples: int | None = None  # random
    seed: int | None = None  # random
    save_runs: bool = False  # keep every point's run(s) under DIR/runs/<hash>
    source: str = ""  # the study file's text, copied into the output
    metrics: tuple[str, ...] = ()  # metric strings over the run's signals (signal_metrics), simulate only
    controller: str | None = None  # "FILE.py:FUNCTION", the file's path absolute (user_code), simulate only
    arm_note: str | None = None  # the note line naming the rig keys of the arm that fell back to the paper's values
    check: bool = False  # check each point's run(s) for their accuracy (``simulate(check=True)``)

    def values(self) -> list[dict]:
        """Swept values of every point, in study order (grid: the last key varies fastest)."""
        keys = [p.key for p in self.parameters]
        if self.sample == "grid":
            return [
                dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(p.values or () for p in self.parameters))
            ]
        assert self.samples is not None and self.seed is not None  # study_from_dict requires them with "random"
        columns = [p.sample(self.samples, self.seed) for p in self.parameters]
        return [dict(zip(keys, row, strict=True)) for row in zip(*columns, strict=True)]

    def points(self) -> list[Point]:
        """Every point, resolved; a ValueError if not a single point is valid (the study itself is wrong)."""
        from flexarm_pin.studies.sweep.points import resolve, unresolved_key

        points = []
        for i, values in enumerate(self.values()):
            scenario = apply_values(self.base, values)
            try:
                spec = resolve(self.run, scenario, metrics=self.metrics, controller=self.controller, check=self.check)
            except ValueError as e:
                points.append(Point(i, values, unresolved_key(self.run, scenario), None, one_line(e)))
            else:
                points.append(Point(i, values, spec.key, spec))
        if points and all(p.spec is None for p in points):
            raise ConfigError(f"no point of the study is valid; point 0: {points[0].error}")
        return points


def load_study(path: str | Path) -> Study:
    """Read and validate a study TOML (see the module docstring)."""
    path = Path(path)
    d = read_toml(path)
    return study_from_dict(d, path.parent, name=path.stem, source=path.read_text())


def study_from_dict(d: dict, base_dir: Path, *, name: str = "study", source: str = "") -> Study:
    """A study dict -> Study, or a one-line ValueError naming the bad key."""
    check_table(d, {"study", "base", "parameters"}, "")
    s = check_table(d.get("study", {}), STUDY_KEYS, "study")
    run = choice(s, "run", "simulate", RUNS, "study")
    sample = choice(s, "sample", "grid", SAMPLES, "study")
    name = s.get("name", name)
    if not isinstance(name, str) or not name:
        raise ConfigError("study.name must be a non-empty string")
    save_runs, check = s.get("save_runs", False), s.get("check", False)
    for key, flag in (("save_runs", save_runs), ("check", check)):
        if not isinstance(flag, bool):
            raise ConfigError(f"study.{key} must be true or false, got {flag!r}")
    samples = seed = None
    if sample == "random":
        for key in ("samples", "seed"):
            if key not in s:
                raise ConfigError(f"study.{key} is needed with sample = 'random'")
            if isinstance(s[key], bool) or not isinstance(s[key], int) or s[key] < (1 if key == "samples" else 0):
                raise ConfigError(f"study.{key} must be a {'positive' if key == 'samples' else 'non-negative'} integer")
        samples, seed = s["samples"], s["seed"]
    else:
        for key in ("samples", "seed"):
            if key in s:
                raise ConfigError(f"study.{key} needs sample = 'random'")

    metrics: tuple[str, ...] = ()
    if "metrics" in s:
        if run != "simulate":
            raise ConfigError("study.metrics needs run = 'simulate'")
        metrics = tuple(m.text for m in parse_metrics(s["metrics"]))

    controller = _controller(s, run, base_dir)
    base: dict = paper_base() if run == "paper" else {}
    if "scenario" in s:
        if not isinstance(s["scenario"], str):
            raise ConfigError("study.scenario must be a file name")
        spath = base_dir / s["scenario"]
        _merge(base, _absolute_paths(with_arm_file(read_scenario(spath), spath.parent), spath.parent))
    if "case" in s:
        if run != "paper":
            raise ConfigError("study.case needs run = 'paper' (with run = 'simulate' give [base.trajectory])")
        if s["case"] not in ("linear", "parabolic"):
            raise ConfigError(f"study.case must be 'linear' or 'parabolic', got {s['case']!r}")
        base["trajectory"]["kind"] = s["case"]
    if isinstance(d.get("base"), dict):
        _check_supported(d["base"], "base", run)
    _check_supported(base, "scenario", run)
    if "base" in d:
        _merge(base, _absolute_paths(with_arm_file(check_table(d["base"], set(_sections(run)), "base"), base_dir), base_dir))
    sections = _sections(run)
    check_table(base, set(sections), "scenario")
    for section, keys in sections.items():
        if keys is not None and section in base:
            check_table(base[section], keys, section)  # e.g. simulation.duration means nothing to a paper run

    ptable = check_table(d.get("parameters", {}), None, "parameters")
    if not ptable:
        raise ConfigError("parameters: give at least one key to vary")
    parameters = tuple(_parameter(key, spec, sample, run, base, base_dir) for key, spec in ptable.items())
    _check_effective(parameters, base)
    note = _arm_note(base, parameters, name)
    return Study(name, run, base, parameters, sample, samples, seed, save_runs, source, metrics, controller, note, check)


def _controller(s: dict, run: str, base_dir: Path) -> str | None:
    """``study.controller`` ("FILE.py:FUNCTION", the file relative to the study) with the file's path made absolute."""
    if "controller" not in s:
        return None
    from flexarm_pin.control.user_code import parse_spec

    text = s["controller"]
    if run != "simulate":
        raise ConfigError("study.controller needs run = 'simulate'")
    if not isinstance(text, str):
        raise ConfigError(f"study.controller must be FILE.py:FUNCTION, got {text!r}")
    file, sep, function = text.rpartition(":")
    try:
        path, function = parse_spec(f"{(base_dir / file).resolve()}{sep}{function}" if sep and file else text)
    except ValueError as e:
        raise ConfigError(str(e).replace("--controller", "study.controller", 1)) from e
    return f"{path}:{function}"


def _arm_note(base: dict, parameters: tuple[Parameter, ...], name: str) -> str | None:
    """The note line naming the rig keys that the study's arm (any point's: its swept keys given) leaves to the
    paper's values, as ``config.ArmFile.note``; None for the paper's arm (no arm keys) or a URDF."""
    from flexarm_pin.config.files import defaulted_keys

    arm = base.get("arm")
    if not isinstance(arm, dict) or not arm or "urdf" in arm or any(p.key == "arm.urdf" for p in parameters):
        return None
    swept = apply_values({"arm": arm}, {p.key: 0 for p in parameters if p.key.startswith("arm.")})["arm"]
    keys = defaulted_keys(swept)
    if not keys:
        return None
    return f"note: study {name}: the arm's {', '.join(keys)} fell back to the paper's values (flexarm show lists an arm file's)"


def paper_base() -> dict:
    """The base scenario of ``run = "paper"``: the paper's arm, linear case, friction and cogging on, its gains."""
    from flexarm_pin.studies.paper import KD, KD_PD, KP

    return {
        "trajectory": {"kind": "linear"},
        "disturbances": {"friction": True, "cogging": True},
        "control": {"kp": list(KP), "kd": list(KD), "kd_pd": list(KD_PD)},
    }


def _sections(run: str) -> dict[str, set[str] | None]:
    """Scenario sections a run accepts, with their keys (None: checked by the arm parser)."""
    sim_keys = {f.name for f in fields(SimulationSettings)}
    dist_keys = {"friction", "cogging"} | set(FRICTION_KEYS) | set(COGGING_KEYS)
    if run == "paper":
        return {
            "arm": None,
            "simulation": set(STEPPING_KEYS),
            "disturbances": dist_keys,
            "trajectory": {"kind", "t_f", "extension"},
            "control": CONTROL_KEYS["paper"],
            "paper": PAPER_KEYS,
        }
    return {
        "arm": None,
        "simulation": sim_keys,
        "input": set(INPUT_KEYS),
        "disturbances": dist_keys,
        "trajectory": {"kind", "t_f", "extension", "elbow"},
        "control": CONTROL_KEYS["simulate"],
        "initial": {"theta", "rates", "equilibrium"},
    }


def _check_supported(scenario: dict, where: str, run: str) -> None:
    """A scenario section that ``flexarm simulate`` reads and a study of ``run`` does not: a ValueError naming it."""
    for section, why in UNSUPPORTED[run].items():
        if section in scenario:
            raise ConfigError(f"{where}.{section}: not supported in studies with run = {run!r} ({why})")


def _parameter(key: str, spec: Any, sample: str, run: str, base: dict, base_dir: Path) -> Parameter:
    where = f"parameters.{key}"
    check_key(key, run, base)
    if isinstance(spec, list):
        spec = {"values": spec}
    if not isinstance(spec, dict):
        raise ConfigError(f"{where} must be a list of values or a table")
    if "distribution" in spec:
        if sample != "random":
            raise ConfigError(f"{where}: a distribution needs study.sample = 'random'")
        dist = spec["distribution"]
        if dist not in DISTRIBUTIONS:
            raise ConfigError(f"{where}.distribution must be one of {tuple(DISTRIBUTIONS)}, got {dist!r}")
        names = DISTRIBUTIONS[dist]
        check_table(spec, {"distribution", *names}, where)
        missing = [n for n in names if n not in spec]
        if missing:
            raise ConfigError(f"{where}: distribution {dist!r} needs {missing[0]}")
        if dist == "choice":
            return Parameter(key, _value_list(spec["values"], f"{where}.values", key, base_dir), "choice")
        args = {n: _finite(spec[n], f"{where}.{n}") for n in names}
        if dist == "uniform" and not args["low"] < args["high"]:
            raise ConfigError(f"{where}: low must be below high")
        for n in ("std", "sigma", "median"):
            if n in args and args[n] <= 0:
                raise ConfigError(f"{where}.{n} must be positive, got {args[n]!r}")
        return Parameter(key, None, dist, tuple(args.items()))
    if sample == "random":
        raise ConfigError(f"{where}: with sample = 'random' give a distribution (e.g. distribution = 'choice', values = [...])")
    if "values" in spec:
        check_table(spec, {"values"}, where)
        return Parameter(key, _value_list(spec["values"], f"{where}.values", key, base_dir))
    check_table(spec, {"start", "stop", "num", "log"}, where)
    for n in ("start", "stop", "num"):
        if n not in spec:
            raise ConfigError(f"{where}: give values = [...] or start, stop and num")
    num = spec["num"]
    if isinstance(num, bool) or not isinstance(num, int) or num < 1:
        raise ConfigError(f"{where}.num must be a positive integer, got {num!r}")
    start, stop = _finite(spec["start"], f"{where}.start"), _finite(spec["stop"], f"{where}.stop")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise ConfigError(f"{where}.log must be true or false")
    if log and (start <= 0 or stop <= 0):
        raise ConfigError(f"{where}: log = true needs positive start and stop")
    x = np.geomspace(start, stop, num) if log else np.linspace(start, stop, num)
    values: tuple
    if _leaf(key) in INTEGER_KEYS:
        values = tuple(dict.fromkeys(int(round(v)) for v in x))
        if len(values) < num:
            raise ConfigError(f"{where}: {num} integers between {start:g} and {stop:g} repeat; lower num")
    else:
        values = tuple(float(v) for v in x)
    return Parameter(key, values)


def _value_list(values: Any, where: str, key: str, base_dir: Path) -> tuple:
    if not isinstance(values, list) or not values:
        raise ConfigError(f"{where} must be a non-empty list")
    for v in values:
        if not isinstance(v, (bool, int, float, str)) or (isinstance(v, float) and not math.isfinite(v)):
            raise ConfigError(f"{where} must hold numbers, booleans or strings, got {v!r}")
    if _path_key(key):
        values = [str(base_dir / str(v)) for v in values]
    if len(set(map(repr, values))) != len(values):
        raise ConfigError(f"{where} repeats a value")
    return tuple(values)


def parse_key(key: str) -> list[tuple[str, int | None]]:
    parts = []
    for part in key.split("."):
        m = _KEY_PART.match(part)
        if m is None:
            raise ConfigError(f"parameters.{key}: malformed key (expected e.g. arm.links[1].segments)")
        parts.append((m.group(1), None if m.group(2) is None else int(m.group(2))))
    return parts


def _leaf(key: str) -> str:
    return parse_key(key)[-1][0]


def _path_key(key: str) -> bool:
    parts = parse_key(key)
    return len(parts) == 2 and (parts[0][0], parts[1][0]) in PATH_KEYS


def check_key(key: str, run: str, base: dict) -> None:
    """Raise a ValueError naming ``key`` unless it addresses a scenario value of this run."""
    where = f"parameters.{key}"
    parts = parse_key(key)
    sections = _sections(run)
    (section, idx), rest = parts[0], parts[1:]
    if section in UNSUPPORTED[run]:
        raise ConfigError(f"{where}: not supported in studies with run = {run!r} ({UNSUPPORTED[run][section]})")
    if section not in sections:
        raise ConfigError(f"{where}: unknown section {section!r} for run = {run!r} (allowed: {', '.join(sections)})")
    if idx is not None or not rest:
        raise ConfigError(f"{where}: name a key inside [{section}], e.g. {section}.<key>")
    if section == "arm":
        check_arm_key(where, rest, run, base.get("arm", {}))
        return
    if len(rest) != 1:
        raise ConfigError(f"{where}: [{section}] has no sub-tables")
    name, i = rest[0]
    allowed = sections[section] or set()  # None only for [arm], handled above
    if name not in allowed:
        raise ConfigError(f"{where}: unknown key {name!r} in [{section}] (allowed: {', '.join(sorted(allowed))})")
    if i is not None:
        if name not in LIST_KEYS:
            raise ConfigError(f"{where}: {section}.{name} is not a list")
        if not isinstance(_list_default(base, section, name), list):
            raise ConfigError(f"{where}: the base scenario has no {section}.{name} list to index")
        if not 1 <= i <= len(_list_default(base, section, name)):
            raise ConfigError(f"{where}: {section}.{name} has items [1] to [{len(_list_default(base, section, name))}]")


def _list_default(base: dict, section: str, name: str):
    if name in base.get(section, {}):
        return base[section][name]
    if name == "cogging_coefficients":
        from flexarm_pin.model.torques import PAPER_COGGING_COEFFICIENTS

        return list(PAPER_COGGING_COEFFICIENTS)
    return None


def _check_effective(parameters: tuple[Parameter, ...], base: dict) -> None:
    """A swept friction or cogging parameter while that disturbance is off (and not swept) changes nothing."""
    swept = {p.key for p in parameters}
    dist = base.get("disturbances", {})
    for flag, keys in (("friction", FRICTION_KEYS), ("cogging", COGGING_KEYS)):
        on = dist.get(flag, False) is True or f"disturbances.{flag}" in swept
        for p in parameters:
            parts = parse_key(p.key)
            if parts[0][0] == "disturbances" and parts[1][0] in keys and not on:
                raise ConfigError(f"parameters.{p.key} has no effect: disturbances.{flag} is off (set it in [base] or sweep it)")
    if any(parse_key(p.key)[:2] == [("arm", None), ("urdf", None)] for p in parameters):
        if any(p.key.startswith("arm.") and p.key != "arm.urdf" for p in parameters):
            raise ConfigError("parameters: arm.urdf cannot vary together with other arm keys")


def apply_values(base: dict, values: dict) -> dict:
    """The base scenario with the swept values set (a new dict; keys already checked)."""
    d = copy.deepcopy(base)
    for key, value in values.items():
        parts = parse_key(key)
        if parts[0][0] == "arm":
            set_arm_value(d, parts[1:], value)
            continue
        section = d.setdefault(parts[0][0], {})
        name, i = parts[1]
        if i is None:
            section[name] = value
        else:
            items = list(_list_default(d, parts[0][0], name))
            items[i - 1] = value
            section[name] = items
    return d


def _finite(x: Any, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise ConfigError(f"{where} must be a finite number, got {x!r}")
    return float(x)


def _merge(base: dict, over: dict) -> None:
    """Merge scenario tables: tables merge key by key, anything else (arrays of links) replaces."""
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            if k == "arm" and ("urdf" in v) != ("urdf" in base[k]):
                base[k] = copy.deepcopy(v)
            else:
                _merge(base[k], v)
        else:
            base[k] = copy.deepcopy(v)


def _absolute_paths(d: dict, base_dir: Path) -> dict:
    d = copy.deepcopy(d)
    for section, key in PATH_KEYS:
        if isinstance(d.get(section), dict) and isinstance(d[section].get(key), str):
            d[section][key] = str((base_dir / d[section][key]).resolve())
    return d
