"""Typed, validated study configs read from TOML (``docs/design.md`` §8).

A config file has the tables ``[study]``, ``[task]``, ``[uncertainty]``, ``[human]``,
``[safety]``, ``[stop_time]`` and ``[plant]``; every key is optional and defaults to the
paper's setting (or ``docs/design.md`` §8 where the paper is silent). Unknown tables or keys, wrong
types and out-of-range values raise :class:`ConfigError` with a one-line message naming
the key (``table.key``) and what is allowed. Loading writes nothing.

The parsed :class:`StudyConfig` builds the library's configs: :meth:`StudyConfig.sim`
(``SimConfig`` with plant, stop-time, safety, human and supervisor parts),
:meth:`StudyConfig.uncertainty` (one ``Uncertainty`` per payload bound) and
:meth:`StudyConfig.task`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import tomllib
from typing import Any

__all__ = ["ConfigError", "StudyConfig", "load_config", "parse_config", "SCHEMA"]


class ConfigError(ValueError):
    """A config problem; the message names the key and the allowed range."""


def _num(lo=None, hi=None, lo_open=False, integer=False):
    return dict(kind="int" if integer else "float", lo=lo, hi=hi, lo_open=lo_open)


# (table, key) -> (default, spec). Ranges are inclusive unless lo_open.
SCHEMA: dict[str, dict[str, tuple[Any, dict]]] = {
    "study": {
        "name": ("study", dict(kind="str")),
        "robot": ("panda", dict(kind="choice", choices=("panda",))),
        "runs": (100, _num(1, 100_000, integer=True)),
        "seed": (0, _num(0, 2**31 - 1, integer=True)),
        "payload_bounds": (
            (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5),
            dict(kind="floats", lo=0.0, hi=20.0),
        ),
        "horizon_s": (60.0, _num(0.0, 3600.0, lo_open=True)),
        "planning": ("ia_rnea", dict(kind="choice", choices=("ia_rnea", "nominal"))),
        "chunk_runs": (0, _num(0, 100_000, integer=True)),
        "slots": (0, _num(0, 100_000, integer=True)),
    },
    "task": {
        "waypoints": (5, _num(1, 50, integer=True)),
        "segment_time": (2.0, _num(0.1, 60.0)),
    },
    "uncertainty": {
        "mass": (0.05, _num(0.0, 1.0)),
        "com": (0.025, _num(0.0, 1.0)),
        "inertia": (0.05, _num(0.0, 1.0)),
        "friction": (0.10, _num(0.0, 1.0)),
        "payload_com": ((0.0, 0.0, 0.05), dict(kind="vec3")),
        "payload_radius_of_gyration": (0.05, _num(0.0, 1.0)),
    },
    "human": {
        "speed": (1.6, _num(0.0, 5.0)),
        "acceleration": (2.0, _num(0.0, 50.0, lo_open=True)),
        "path_length": (2.0, _num(0.0, 20.0, lo_open=True)),
        "distance": (0.50, _num(0.0, 20.0, lo_open=True)),
        "cycle_s": (10.0, _num(0.0, 600.0, lo_open=True)),
        "turn_s": (2.0, _num(0.0, 60.0, lo_open=True)),
        "head_radius": (0.12, _num(0.0, 1.0, lo_open=True)),
        "chest_radius": (0.17, _num(0.0, 1.0, lo_open=True)),
        "arm_radius": (0.06, _num(0.0, 1.0, lo_open=True)),
    },
    "safety": {
        "reaction_time": (0.005, _num(0.0, 1.0)),
        "xi": (0.01, _num(0.0, 1.0)),
        "r_v": (0.08, _num(0.0, 1.0)),
        "v_h": (1.6, _num(0.0, 5.0)),
        "restart_hysteresis": (0.05, _num(0.0, 1.0)),
        "restart_time": (0.5, _num(0.0, 10.0, lo_open=True)),
    },
    "stop_time": {
        "grid": (32, _num(2, 1024, integer=True)),
        "samples": (16, _num(2, 1024, integer=True)),
        "newton_iters": (4, _num(0, 64, integer=True)),
        "t_min": (0.005, _num(0.0, 10.0, lo_open=True)),
        "t_wc": (0.5, _num(0.0, 10.0, lo_open=True)),
        "w0": (1.0, _num(0.0, 1e6, lo_open=True)),
        "w1": (0.1, _num(0.0, 1e6, lo_open=True)),
        "mode": ("samples", dict(kind="choice", choices=("samples", "continuous"))),
        "method": ("regressor", dict(kind="choice", choices=("naive", "barycentric", "regressor"))),
        # The screened grid search (same result; 0: every grid point in full).
        "screen": (1, _num(0, 1024, integer=True)),
    },
    "plant": {
        "backend": ("mjx", dict(kind="choice", choices=("mjx",))),
        "dt": (0.001, _num(0.0, 0.01, lo_open=True)),
        "kp": (2500.0, _num(0.0, 1e7, lo_open=True)),
        "kd": (100.0, _num(0.0, 1e5, lo_open=True)),
        "saturate": (True, dict(kind="bool")),
        "friction_eps": (0.05, _num(0.0, 10.0, lo_open=True)),
    },
}


def _range_text(spec) -> str:
    lo, hi = spec.get("lo"), spec.get("hi")
    left = "(" if spec.get("lo_open") else "["
    return f"{left}{lo}, {hi}]"


def _check(table: str, key: str, value, spec):
    where = f"{table}.{key}"
    kind = spec["kind"]
    if kind == "str":
        if not isinstance(value, str) or not value or any(c in value for c in "/\\\0"):
            raise ConfigError(f"{where}: expected a non-empty name without '/', got {value!r}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if kind == "choice":
        if value not in spec["choices"]:
            raise ConfigError(f"{where}: expected one of {list(spec['choices'])}, got {value!r}")
        return value
    if kind == "vec3":
        if (
            not isinstance(value, list | tuple)
            or len(value) != 3
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
            or not all(math.isfinite(v) for v in value)
        ):
            raise ConfigError(f"{where}: expected 3 finite numbers (m), got {value!r}")
        return tuple(float(v) for v in value)
    if kind == "floats":
        if not isinstance(value, list | tuple) or not value:
            raise ConfigError(f"{where}: expected a non-empty list of numbers, got {value!r}")
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConfigError(f"{where}: expected numbers, got {v!r}")
            if not spec["lo"] <= v <= spec["hi"]:
                raise ConfigError(f"{where}: {v!r} is outside {_range_text(spec)}")
            out.append(float(v))
        if len(set(out)) != len(out):
            raise ConfigError(f"{where}: values must be distinct, got {value!r}")
        return tuple(out)
    integer = kind == "int"
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or (integer and not isinstance(value, int))
    ):
        what = "an integer" if integer else "a number"
        raise ConfigError(f"{where}: expected {what}, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{where}: expected a finite number, got {value!r}")
    lo, hi = spec["lo"], spec["hi"]
    bad = (lo is not None and (value <= lo if spec["lo_open"] else value < lo)) or (
        hi is not None and value > hi
    )
    if bad:
        raise ConfigError(f"{where}: {value!r} is outside {_range_text(spec)}")
    return int(value) if integer else float(value)


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    """A validated study: ``values[table][key]`` for every key of :data:`SCHEMA`."""

    values: dict

    def __getitem__(self, table: str) -> dict:
        return self.values[table]

    @property
    def name(self) -> str:
        return self.values["study"]["name"]

    def digest(self) -> str:
        """sha256 of the canonical JSON of the values (the provenance's config hash)."""
        blob = json.dumps(self.values, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()

    def replace(self, table: str, **kw) -> StudyConfig:
        vals = {t: dict(v) for t, v in self.values.items()}
        for k, v in kw.items():
            if k not in SCHEMA[table]:
                raise ConfigError(f"{table}.{k}: unknown key")
            vals[table][k] = _check(table, k, v, SCHEMA[table][k][1])
        return parse_config(vals)

    # -- the library's configs ---------------------------------------------------------
    def task(self):
        from rssm_jax.trajectory import TaskConfig

        t = self.values["task"]
        return TaskConfig(n_waypoints=t["waypoints"], segment_time=t["segment_time"])

    @property
    def t_n(self) -> float:
        t = self.values["task"]
        return t["waypoints"] * t["segment_time"]

    def uncertainty(self, payload_bound: float):
        from rssm_jax.robot import Uncertainty

        u = self.values["uncertainty"]
        return Uncertainty(
            mass=u["mass"],
            com=u["com"],
            inertia=u["inertia"],
            friction=u["friction"],
            payload_mass=(0.0, payload_bound),
            payload_com=u["payload_com"],
            payload_radius_of_gyration=u["payload_radius_of_gyration"],
        )

    def sim(self):
        from rssm_jax.human import HumanConfig
        from rssm_jax.plant import PlantConfig
        from rssm_jax.safety import SafetyConfig
        from rssm_jax.simulate import SimConfig
        from rssm_jax.stoptime import StopTimeConfig
        from rssm_jax.supervisor import SupervisorConfig

        v = self.values
        h, s, st, p = v["human"], v["safety"], v["stop_time"], v["plant"]
        try:
            human = HumanConfig(
                speed=h["speed"],
                accel=h["acceleration"],
                path_length=h["path_length"],
                distance=h["distance"],
                cycle_s=h["cycle_s"],
                turn_s=h["turn_s"],
                head_radius=h["head_radius"],
                chest_radius=h["chest_radius"],
                arm_radius=h["arm_radius"],
            )
        except ValueError as e:
            raise ConfigError(f"human: {e}") from None
        try:
            sim = SimConfig(
                horizon_s=v["study"]["horizon_s"],
                plant=PlantConfig(
                    dt=p["dt"],
                    kp=p["kp"],
                    kd=p["kd"],
                    saturate=p["saturate"],
                    friction_eps=p["friction_eps"],
                ),
                stop_time=StopTimeConfig(
                    grid=st["grid"],
                    samples=st["samples"],
                    newton_iters=st["newton_iters"],
                    t_min=st["t_min"],
                    t_wc=st["t_wc"],
                    w0=st["w0"],
                    w1=st["w1"],
                    mode=st["mode"],
                    method=st["method"],
                    screen=st["screen"],
                ),
                safety=SafetyConfig(t_r=s["reaction_time"], xi=s["xi"], r_v=s["r_v"], v_h=s["v_h"]),
                human=human,
                supervisor=SupervisorConfig(
                    t_ramp=s["restart_time"], hysteresis=s["restart_hysteresis"], t_n=self.t_n
                ),
            )
        except ValueError as e:  # keys each in range, together impossible
            raise ConfigError(str(e)) from None
        return sim


def parse_config(raw: dict) -> StudyConfig:
    """Validates a dict of tables (as read from TOML); fills defaults."""
    if not isinstance(raw, dict):
        raise ConfigError(f"config: expected tables, got {type(raw).__name__}")
    for table in raw:
        if table not in SCHEMA:
            raise ConfigError(f"[{table}]: unknown table; allowed: {sorted(SCHEMA)}")
        if not isinstance(raw[table], dict):
            raise ConfigError(f"[{table}]: expected a table, got {raw[table]!r}")
        for key in raw[table]:
            if key not in SCHEMA[table]:
                raise ConfigError(f"{table}.{key}: unknown key; allowed: {sorted(SCHEMA[table])}")
    values = {}
    for table, keys in SCHEMA.items():
        given = raw.get(table, {})
        values[table] = {
            key: _check(table, key, given[key], spec) if key in given else default
            for key, (default, spec) in keys.items()
        }
    st = values["stop_time"]
    if not st["t_min"] < st["t_wc"]:
        raise ConfigError(
            f"stop_time.t_min: {st['t_min']} must be below stop_time.t_wc = {st['t_wc']}"
        )
    t_n = values["task"]["waypoints"] * values["task"]["segment_time"]
    if values["study"]["horizon_s"] < t_n:
        raise ConfigError(
            f"study.horizon_s: {values['study']['horizon_s']} is shorter than the task "
            f"(task.waypoints × task.segment_time = {t_n} s)"
        )
    return StudyConfig(values)


def load_config(path: str | os.PathLike) -> StudyConfig:
    """Reads and validates a TOML study config; a missing file or bad TOML is a ConfigError."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ConfigError(f"{path}: no such config file")
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None
    return parse_config(raw)
