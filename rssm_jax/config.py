"""Typed, validated study configs read from TOML (``docs/design.md`` §8).

A config file has the tables ``[study]``, ``[robot]``, ``[task]``, ``[uncertainty]``,
``[human]``, ``[safety]``, ``[stop_time]`` and ``[plant]``; every key is optional and
defaults to the paper's setting (or ``docs/design.md`` §8 where the paper is silent). A key
that sets a field of the library's configs (``SafetyConfig.t_r`` for
``safety.reaction_time``, ...) takes that field's default.

``[robot]`` is the paper's Panda (Table A1) unless ``model`` names an MJCF (``.xml``) or
URDF (``.urdf``) file, relative to the config file: ``joints`` or ``tool_site`` choose
its arm, ``tau_max``/``qd_max`` give or replace its limits, ``ready`` is the tasks' start
pose (default: the Panda's ready pose, else mid-range) and ``zones`` the safety zones as
(start, end) frame pairs (``base``, ``link1``..``linkN``, ``flange``, ``tool``; required
for a model file). The config's hash covers the model file's content.

Unknown tables or keys, wrong types and out-of-range values raise :class:`ConfigError`
with a one-line message naming the key (``table.key``) and what is allowed. Loading
writes nothing.

The parsed :class:`StudyConfig` builds the library's configs: :meth:`StudyConfig.sim`
(``SimConfig`` with plant, stop-time, safety, human and supervisor parts),
:meth:`StudyConfig.uncertainty` (one ``Uncertainty`` per payload bound) and
:meth:`StudyConfig.task`.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import hashlib
import itertools
import json
import math
import os
import tomllib
from typing import Any

import numpy as np

__all__ = ["ConfigError", "StudyConfig", "load_config", "parse_config", "SCHEMA"]


class ConfigError(ValueError):
    """A config problem; the message names the key and the allowed range."""


def _num(lo=None, hi=None, lo_open=False, integer=False):
    return dict(kind="int" if integer else "float", lo=lo, hi=hi, lo_open=lo_open)


@dataclasses.dataclass(frozen=True)
class _Field:
    """The default of a key that sets a library dataclass's field: field ``name`` of the
    class ``cls`` in ``rssm_jax/<module>.py``, where that default is written."""

    module: str
    cls: str
    name: str


_SIM = functools.partial(_Field, "simulate", "SimConfig")
_TASK = functools.partial(_Field, "trajectory", "TaskConfig")
_UNCERTAINTY = functools.partial(_Field, "robot", "Uncertainty")
_HUMAN = functools.partial(_Field, "human", "HumanConfig")
_SAFETY = functools.partial(_Field, "safety", "SafetyConfig")
_SUPERVISOR = functools.partial(_Field, "supervisor", "SupervisorConfig")
_STOP_TIME = functools.partial(_Field, "stoptime", "StopTimeConfig")
_PLANT = functools.partial(_Field, "plant", "PlantConfig")

# (table, key) -> (default, spec); a _Field stands for the default of the dataclass field
# that the key sets, so that it is written in one place. Ranges are inclusive unless lo_open.
SCHEMA: dict[str, dict[str, tuple[Any, dict]]] = {
    "study": {
        "name": ("study", dict(kind="str")),
        "runs": (100, _num(1, 100_000, integer=True)),
        "seed": (0, _num(0, 2**31 - 1, integer=True)),
        "payload_bounds": (
            (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5),
            dict(kind="floats", lo=0.0, hi=20.0),
        ),
        "horizon_s": (_SIM("horizon_s"), _num(0.0, 3600.0, lo_open=True)),
        "planning": ("ia_rnea", dict(kind="choice", choices=("ia_rnea", "nominal"))),
        "chunk_runs": (0, _num(0, 100_000, integer=True)),
        "slots": (0, _num(0, 100_000, integer=True)),
    },
    "robot": {
        "model": ("panda", dict(kind="model")),
        "joints": ((), dict(kind="names")),
        "tool_site": ("", dict(kind="name")),
        "tau_max": ((), dict(kind="vector", lo=0.0, hi=1e5, lo_open=True)),
        "qd_max": ((), dict(kind="vector", lo=0.0, hi=100.0, lo_open=True)),
        "ready": ((), dict(kind="vector", lo=-100.0, hi=100.0)),
        "zones": ((), dict(kind="zones")),
        "base_radius": (0.10, _num(0.0, 5.0)),
    },
    "task": {
        "waypoints": (_TASK("n_waypoints"), _num(1, 50, integer=True)),
        "segment_time": (_TASK("segment_time"), _num(0.1, 60.0)),
        # The ia_rnea method that verifies a task ("": stop_time.method).
        "method": ("", dict(kind="choice", choices=("", "naive", "barycentric", "regressor"))),
        # Waypoints are drawn in the middle range_fraction of each joint's box: q_lo..q_hi
        # (rad, default the joint ranges), less limit_margin at both ends.
        "range_fraction": (1.0, _num(0.0, 1.0, lo_open=True)),
        "q_lo": ((), dict(kind="vector", lo=-100.0, hi=100.0)),
        "q_hi": ((), dict(kind="vector", lo=-100.0, hi=100.0)),
        "limit_margin": (_TASK("limit_margin"), _num(0.0, 1.0)),
    },
    "uncertainty": {
        # The relative bounds, each a half-width in [0, 1].
        **{
            key: (_UNCERTAINTY(key), _num(0.0, 1.0))
            for key in ("mass", "com", "inertia", "friction", "armature")
        },
        "payload_com": (_UNCERTAINTY("payload_com"), dict(kind="vec3")),
        "payload_radius_of_gyration": (_UNCERTAINTY("payload_radius_of_gyration"), _num(0.0, 1.0)),
    },
    "human": {
        "speed": (_HUMAN("speed"), _num(0.0, 5.0)),
        "acceleration": (_HUMAN("accel"), _num(0.0, 50.0, lo_open=True)),
        "path_length": (_HUMAN("path_length"), _num(0.0, 20.0, lo_open=True)),
        # The walking line: its midpoint and direction in the base frame's x-y plane.
        "origin": (_HUMAN("origin"), dict(kind="vec", n=2, lo=-20.0, hi=20.0)),
        "direction": (_HUMAN("direction"), dict(kind="vec", n=2, lo=-1.0, hi=1.0)),
        "floor_z": (_HUMAN("floor_z"), _num(-10.0, 10.0)),
        "cycle_s": (_HUMAN("cycle_s"), _num(0.0, 600.0, lo_open=True)),
        "turn_s": (_HUMAN("turn_s"), _num(0.0, 60.0, lo_open=True)),
        "head_radius": (_HUMAN("head_radius"), _num(0.0, 1.0, lo_open=True)),
        "chest_radius": (_HUMAN("chest_radius"), _num(0.0, 1.0, lo_open=True)),
        "arm_radius": (_HUMAN("arm_radius"), _num(0.0, 1.0, lo_open=True)),
        # The posture (body frame, m): x forward, y left, z up above the floor.
        "head_z": (_HUMAN("head_z"), dict(kind="vec", n=2, lo=0.0, hi=3.0)),
        "chest_z": (_HUMAN("chest_z"), dict(kind="vec", n=2, lo=0.0, hi=3.0)),
        "shoulder": (_HUMAN("shoulder"), dict(kind="vec", n=3, lo=-1.0, hi=3.0)),
        "upper_arm_length": (_HUMAN("upper_arm_length"), _num(0.0, 1.5)),
        "forearm_length": (_HUMAN("forearm_length"), _num(0.0, 1.5)),
        "upper_arm_dir": (_HUMAN("upper_arm_dir"), dict(kind="vec", n=3, lo=-1e3, hi=1e3)),
        "forearm_dir": (_HUMAN("forearm_dir"), dict(kind="vec", n=3, lo=-1e3, hi=1e3)),
    },
    "safety": {
        "reaction_time": (_SAFETY("t_r"), _num(0.0, 1.0)),
        "xi": (_SAFETY("xi"), _num(0.0, 1.0)),
        "r_v": (_SAFETY("r_v"), _num(0.0, 1.0)),
        "v_h": (_SAFETY("v_h"), _num(0.0, 5.0)),
        "restart_hysteresis": (_SUPERVISOR("hysteresis"), _num(0.0, 1.0)),
        "restart_time": (_SUPERVISOR("t_ramp"), _num(0.0, 10.0, lo_open=True)),
    },
    "stop_time": {
        "grid": (_STOP_TIME("grid"), _num(2, 1024, integer=True)),
        "samples": (_STOP_TIME("samples"), _num(2, 1024, integer=True)),
        "newton_iters": (_STOP_TIME("newton_iters"), _num(0, 64, integer=True)),
        "t_min": (_STOP_TIME("t_min"), _num(0.0, 10.0, lo_open=True)),
        "t_wc": (_STOP_TIME("t_wc"), _num(0.0, 10.0, lo_open=True)),
        "w0": (_STOP_TIME("w0"), _num(0.0, 1e6, lo_open=True)),
        "w1": (_STOP_TIME("w1"), _num(0.0, 1e6, lo_open=True)),
        "mode": (_STOP_TIME("mode"), dict(kind="choice", choices=("samples", "continuous"))),
        "method": (
            _STOP_TIME("method"),
            dict(kind="choice", choices=("naive", "barycentric", "regressor")),
        ),
        # The screened grid search (same result; 0: every grid point in full).
        "screen": (_STOP_TIME("screen"), _num(0, 1024, integer=True)),
        # The share of τ_max that stops and restarts leave to the tracking loop's feedback.
        "torque_reserve": (_STOP_TIME("torque_reserve"), _num(0.0, 0.5)),
    },
    "plant": {
        "dt": (_PLANT("dt"), _num(0.0, 0.01, lo_open=True)),
        "kp": (_PLANT("kp"), _num(0.0, 1e7, lo_open=True)),
        "kd": (_PLANT("kd"), _num(0.0, 1e5, lo_open=True)),
        "saturate": (_PLANT("saturate"), dict(kind="bool")),
        "friction_eps": (_PLANT("friction_eps"), _num(0.0, 10.0, lo_open=True)),
    },
}


# [sweep] varies keys of the other tables: "table.key" = [values], crossed (mode =
# "product"), paired (mode = "zip") or one key at a time with the others at the config's
# values (mode = "one_at_a_time", the baseline first), each under every payload bound.
# The robot and the runs are shared by every variant, and the tasks by the variants of one
# [task] table, so that runs compare pairwise across the variants; these keys are not
# swept (a task's waypoints and segment time set the path's shape and duration; the tasks
# of a sweep pass under each method it plans with, so stop_time.method is the axis).
SWEEP_MODES = ("product", "zip", "one_at_a_time")
_UNSWEPT = ("study.name", "study.runs", "study.seed", "study.payload_bounds",
            "study.chunk_runs", "study.slots", "robot.*", "task.waypoints",
            "task.segment_time", "task.method")


def _sweep_key(key: str) -> tuple[str, str]:
    table, _, name = key.partition(".")
    if table not in SCHEMA or name not in SCHEMA[table]:
        raise ConfigError(
            f"sweep.\"{key}\": not a config key; expected \"table.key\", e.g. "
            "\"human.speed\" or \"safety.reaction_time\""
        )
    if key in _UNSWEPT or f"{table}.*" in _UNSWEPT:
        raise ConfigError(
            f"sweep.\"{key}\": not sweepable (every variant shares the robot, the runs and "
            f"the tasks' shape: {', '.join(_UNSWEPT)}); study.payload_bounds is an axis "
            "already"
        )
    return table, name


def _flat(sweep: dict) -> dict:
    """[sweep] with dotted keys: an unquoted human.speed = [...] is a nested TOML table."""
    flat = {}
    for k, v in sweep.items():
        if isinstance(v, dict):
            flat.update({f"{k}.{k2}": v2 for k2, v2 in v.items()})
        else:
            flat[k] = v
    return flat


def _parse_sweep(raw) -> dict:
    """The [sweep] table validated: {"mode": mode, "table.key": (values, ...), ...}."""
    if not isinstance(raw, dict):
        raise ConfigError(f"[sweep]: expected a table, got {raw!r}")
    flat = _flat(raw)
    mode = flat.pop("mode", "product")
    if mode not in SWEEP_MODES:
        raise ConfigError(f"sweep.mode: expected one of {list(SWEEP_MODES)}, got {mode!r}")
    if not flat:
        raise ConfigError('[sweep]: no axis; give "table.key" = [values, ...]')
    out = {"mode": mode}
    for key, vals in flat.items():
        table, name = _sweep_key(key)
        if not isinstance(vals, list | tuple) or not vals:
            raise ConfigError(f'sweep."{key}": expected a non-empty list of values, got {vals!r}')
        try:
            vals = tuple(_check(table, name, v, SCHEMA[table][name][1]) for v in vals)
        except ConfigError as e:
            raise ConfigError(f"sweep: {e}") from None
        if len(set(vals)) != len(vals):
            raise ConfigError(f'sweep."{key}": values must be distinct, got {list(vals)}')
        out[key] = vals
    lens = {k: len(v) for k, v in out.items() if k != "mode"}
    if mode == "zip" and len(set(lens.values())) > 1:
        raise ConfigError(f"sweep.mode = \"zip\": the lists need one length, got {lens}")
    return out


@functools.cache
def _field_defaults(module: str, cls: str) -> dict[str, ast.expr]:
    """The default expressions of ``cls``'s fields as written in ``rssm_jax/<module>.py``,
    read from the source because importing it would import jax, which the CLI must not
    do before it has validated the config and set XLA's flags."""
    with open(os.path.join(os.path.dirname(__file__), f"{module}.py"), encoding="utf-8") as fh:
        tree = ast.parse(fh.read())
    (node,) = (n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls)
    out = {}
    for stmt in node.body:
        if isinstance(stmt, ast.AnnAssign) and stmt.value is not None:
            value = stmt.value
            if isinstance(value, ast.Call):  # _static(default=...), dataclasses.field(...)
                value = next((k.value for k in value.keywords if k.arg == "default"), None)
            if value is not None:
                out[stmt.target.id] = value
    return out


@functools.cache
def _defaults() -> dict[str, dict[str, Any]]:
    """Every key's default, a _Field's evaluated from its dataclass's source."""
    return {
        table: {
            key: ast.literal_eval(_field_defaults(d.module, d.cls)[d.name])
            if isinstance(d, _Field)
            else d
            for key, (d, _) in keys.items()
        }
        for table, keys in SCHEMA.items()
    }


def _range_text(spec) -> str:
    lo, hi = spec.get("lo"), spec.get("hi")
    left = "(" if spec.get("lo_open") else "["
    return f"{left}{lo}, {hi}]"


# The kinds whose value is taken as it is once it has the right type: kind -> (type, what).
_TYPED = {"bool": (bool, "true or false"), "name": (str, "a name (a string)")}


def _check(table: str, key: str, value, spec):
    where = f"{table}.{key}"
    kind = spec["kind"]
    if kind == "str":
        if not isinstance(value, str) or not value or any(c in value for c in "/\\\0"):
            raise ConfigError(f"{where}: expected a non-empty name without '/', got {value!r}")
        return value
    if kind in _TYPED:
        typ, what = _TYPED[kind]
        if not isinstance(value, typ):
            raise ConfigError(f"{where}: expected {what}, got {value!r}")
        return value
    if kind == "choice":
        if value not in spec["choices"]:
            raise ConfigError(f"{where}: expected one of {list(spec['choices'])}, got {value!r}")
        return value
    if kind == "model":
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{where}: expected \"panda\" or a path to an MJCF/URDF file")
        if value != "panda" and not value.lower().endswith((".xml", ".urdf", ".mjcf")):
            raise ConfigError(
                f"{where}: expected \"panda\" or a .xml (MJCF) / .urdf file, got {value!r}"
            )
        return value
    if kind == "names":
        if not isinstance(value, list | tuple) or not all(
            isinstance(v, str) and v for v in value
        ):
            raise ConfigError(f"{where}: expected a list of names, got {value!r}")
        if len(set(value)) != len(value):
            raise ConfigError(f"{where}: names must be distinct, got {value!r}")
        return tuple(value)
    if kind == "zones":
        ok = isinstance(value, list | tuple) and all(
            isinstance(z, list | tuple) and len(z) == 2 and all(isinstance(p, str) for p in z)
            for z in value
        )
        if not ok:
            raise ConfigError(
                f"{where}: expected a list of [start, end] frame pairs, e.g. "
                f"[[\"link2\", \"link4\"], [\"link7\", \"tool\"]], got {value!r}"
            )
        return tuple(tuple(z) for z in value)
    if kind in ("vector", "vec"):
        if not isinstance(value, list | tuple) or (kind == "vec" and len(value) != spec["n"]):
            what = f"{spec['n']} numbers" if kind == "vec" else "a list of numbers"
            raise ConfigError(f"{where}: expected {what}, got {value!r}")
        for v in value:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConfigError(f"{where}: expected finite numbers, got {v!r}")
            lo, hi = spec["lo"], spec["hi"]
            if (v <= lo if spec.get("lo_open") else v < lo) or v > hi:
                raise ConfigError(f"{where}: {v!r} is outside {_range_text(spec)}")
        return tuple(float(v) for v in value)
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
    """A validated study: ``values[table][key]`` for every key of :data:`SCHEMA`; ``root``
    is the folder that a relative ``robot.model`` path is taken from (the config file's)."""

    values: dict
    root: str = "."

    def __getitem__(self, table: str) -> dict:
        return self.values[table]

    @property
    def name(self) -> str:
        return self.values["study"]["name"]

    def digest(self) -> str:
        """sha256 of the canonical JSON of the values and, for a model file, of its
        content (the provenance's config hash)."""
        blob = json.dumps(self.values, sort_keys=True).encode()
        if self.axes:  # the axes' order orders the points, and so the lanes
            blob += json.dumps(self.axes).encode()
        if self.model_path is not None:
            for path in _model_files(self.model_path):
                with open(path, "rb") as fh:
                    blob += hashlib.sha256(fh.read()).hexdigest().encode()
        return hashlib.sha256(blob).hexdigest()

    @property
    def axes(self) -> tuple[str, ...]:
        """The swept keys ("table.key"), in the [sweep] table's order; () for no sweep."""
        return tuple(k for k in self.values.get("sweep", {}) if k != "mode")

    def points(self) -> list[dict]:
        """The sweep's points, {"table.key": value} each, in order (product: the last
        axis varies fastest; one_at_a_time: the baseline, every key at the config's
        value, then each axis's other values in turn); [{}] for no sweep."""
        sweep = self.values.get("sweep", {})
        lists = [sweep[k] for k in self.axes]
        if not lists:
            return [{}]
        mode = sweep["mode"]
        if mode == "one_at_a_time":
            base = {k: self.baseline(k) for k in self.axes}
            out = [base]
            for k in self.axes:
                out += [dict(base, **{k: v}) for v in sweep[k] if v != base[k]]
            return out
        combos = zip(*lists, strict=True) if mode == "zip" else itertools.product(*lists)
        return [dict(zip(self.axes, c, strict=True)) for c in combos]

    def baseline(self, key: str):
        """The config's own value of a swept ``key`` ("table.key"), its tables less the
        sweep: a one-at-a-time sweep's baseline."""
        table, name = key.split(".", 1)
        return self.values[table][name]

    def pinned(self, pins) -> dict:
        """The sweep point that ``pins`` (``"table.key=value"``, one per swept key; of a
        one-at-a-time sweep, the keys off their baseline) name; a ConfigError lists the
        axes' values when a key is missing or a value is not one of its axis'."""
        oat = self.values.get("sweep", {}).get("mode") == "one_at_a_time"
        point = {k: self.baseline(k) for k in self.axes} if oat else {}
        for item in pins:
            table, name, value = _split_set(item)
            point[f"{table}.{name}"] = _check(table, name, value, SCHEMA[table][name][1])
        if set(point) != set(self.axes) or point not in self.points():
            values = {k: list(self["sweep"][k]) for k in self.axes}
            raise ConfigError(
                f"--set: pin every swept key to one of its values ({values}), e.g. --set "
                f"{self.axes[0]}={self['sweep'][self.axes[0]][0]}"
            )
        return point

    def variant(self, point: dict) -> StudyConfig:
        """The study of one sweep point: this config with ``point``'s keys set and no
        [sweep] (this config itself when it sweeps nothing); a ConfigError names the
        point when its keys do not go together."""
        if not self.axes:
            return self
        if set(point) != set(self.axes):
            raise ConfigError(f"sweep point {_point_text(point)}: give every swept key "
                              f"{list(self.axes)}")
        vals = {t: dict(v) for t, v in self.values.items() if t != "sweep"}
        for key, v in point.items():
            table, name = key.split(".", 1)
            vals[table][name] = v
        try:
            return parse_config(vals, self.root)
        except ConfigError as e:
            raise ConfigError(f"sweep point {_point_text(point)}: {e}") from None

    @property
    def model_path(self) -> str | None:
        """The robot model file (absolute), or None for the built-in Panda."""
        model = self.values["robot"]["model"]
        return None if model == "panda" else os.path.abspath(os.path.join(self.root, model))

    def replace(self, table: str, **kw) -> StudyConfig:
        vals = {t: dict(v) for t, v in self.values.items()}
        if table == "sweep":
            return parse_config({**vals, "sweep": kw}, self.root)
        for k, v in kw.items():
            if k not in SCHEMA[table]:
                raise ConfigError(f"{table}.{k}: unknown key")
            vals[table][k] = _check(table, k, v, SCHEMA[table][k][1])
        return parse_config(vals, self.root)

    # -- the library's configs ---------------------------------------------------------
    def robot(self):
        """The nominal RobotModel of ``[robot]`` (jax's float64 must be on); a model file
        the importer refuses is a ConfigError naming ``robot.model``."""
        import jax

        from rssm_jax.io import load_robot
        from rssm_jax.robot import panda

        r = self.values["robot"]
        n_given = {k: np.asarray(r[k]) for k in ("tau_max", "qd_max") if r[k]}
        if self.model_path is None:
            if r["joints"] or r["tool_site"]:
                raise ConfigError("robot.joints, robot.tool_site: only for a model file")
            robot = panda()
            for key, v in n_given.items():
                if v.shape != (robot.n,):
                    raise ConfigError(f"robot.{key}: {v.size} values for the Panda's 7 joints")
            return robot.replace(**jax.device_put(n_given))
        if not os.path.isfile(self.model_path):
            raise ConfigError(f"robot.model: no such file: {self.model_path}")
        try:
            return load_robot(
                self.model_path,
                joints=r["joints"] or None,
                tool_site=r["tool_site"] or None,
                tau_max=n_given.get("tau_max"),
                qd_max=n_given.get("qd_max"),
            )
        except ValueError as e:
            raise ConfigError(f"robot.model: {e}") from None

    def zones(self, robot) -> tuple:
        """The safety zones' frame pairs: ``robot.zones``, the Panda's by default."""
        from rssm_jax.safety import PANDA_ZONES

        zones = self.values["robot"]["zones"]
        if not zones and self.model_path is not None:
            raise ConfigError(
                f"robot.zones: required for a model file: the links' capsule axes as "
                f"[start, end] frame pairs from 'base', 'link1'..'link{robot.n}', 'flange', "
                "'tool' (link k is the origin of joint k's frame)"
            )
        return zones or PANDA_ZONES

    def task(self, robot=None):
        """The TaskConfig (ready pose, joint box, verifying method) for ``robot`` (default
        :meth:`robot`)."""
        from rssm_jax.trajectory import PANDA_READY, TaskConfig

        robot = self.robot() if robot is None else robot
        t, r = self.values["task"], self.values["robot"]
        n = robot.n
        ready = r["ready"] or (PANDA_READY if self.model_path is None else None)
        if ready is not None and len(ready) != n:
            raise ConfigError(f"robot.ready: {len(ready)} values for the robot's {n} joints")
        lo, hi = np.asarray(robot.q_lo), np.asarray(robot.q_hi)
        for key, v in (("q_lo", t["q_lo"]), ("q_hi", t["q_hi"])):
            if v and len(v) != n:
                raise ConfigError(f"task.{key}: {len(v)} values for the robot's {n} joints")
        box_lo = np.asarray(t["q_lo"]) if t["q_lo"] else lo
        box_hi = np.asarray(t["q_hi"]) if t["q_hi"] else hi
        if np.any(box_lo < lo) or np.any(box_hi > hi) or np.any(box_lo >= box_hi):
            raise ConfigError(
                f"task.q_lo, task.q_hi: need q_lo < q_hi inside the joint ranges "
                f"{lo.round(4).tolist()} .. {hi.round(4).tolist()} rad"
            )
        joint_box = None
        if t["q_lo"] or t["q_hi"] or t["range_fraction"] != 1.0:
            mid, half = 0.5 * (box_lo + box_hi), 0.5 * (box_hi - box_lo) * t["range_fraction"]
            joint_box = (tuple((mid - half).tolist()), tuple((mid + half).tolist()))
        margin = t["limit_margin"]
        lo_m, hi_m = (np.asarray(x) for x in (joint_box or (lo, hi)))
        if np.any(lo_m + margin >= hi_m - margin):
            bad = np.flatnonzero(lo_m + margin >= hi_m - margin).tolist()
            raise ConfigError(
                f"task.limit_margin: {margin} rad leaves no room to draw waypoints at joints "
                f"{bad} (task.q_lo, task.q_hi, task.range_fraction and the joint ranges)"
            )
        if ready is not None and (np.any(np.asarray(ready) < lo) or np.any(np.asarray(ready) > hi)):
            bad = np.flatnonzero((np.asarray(ready) < lo) | (np.asarray(ready) > hi)).tolist()
            raise ConfigError(f"robot.ready: outside the joint ranges at joints {bad}")
        try:
            return TaskConfig(
                n_waypoints=t["waypoints"],
                segment_time=t["segment_time"],
                ready=None if ready is None else tuple(ready),
                joint_box=joint_box,
                limit_margin=t["limit_margin"],
                method=t["method"] or self.values["stop_time"]["method"],
            )
        except ValueError as e:
            raise ConfigError(f"task: {e}") from None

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
            armature=u["armature"],
            payload_mass=(0.0, payload_bound),
            payload_com=u["payload_com"],
            payload_radius_of_gyration=u["payload_radius_of_gyration"],
        )

    def sim(self, robot=None):
        from rssm_jax.human import HumanConfig
        from rssm_jax.plant import PlantConfig
        from rssm_jax.safety import SafetyConfig
        from rssm_jax.simulate import SimConfig
        from rssm_jax.stoptime import StopTimeConfig
        from rssm_jax.supervisor import SupervisorConfig

        robot = self.robot() if robot is None else robot
        v = self.values
        h, s, st, p = v["human"], v["safety"], v["stop_time"], v["plant"]
        try:
            # The [human] keys are HumanConfig's fields, but for acceleration (accel).
            human = HumanConfig(
                **{k: x for k, x in h.items() if k != "acceleration"},
                accel=h["acceleration"],
                # The robot's base: a cylinder from the floor up to its first joint.
                base_radius=v["robot"]["base_radius"],
                base_height=float(np.asarray(robot.pos)[0, 2]),
            )
        except ValueError as e:
            raise ConfigError(f"human: {e}") from None
        try:
            sim = SimConfig(
                horizon_s=v["study"]["horizon_s"],
                # [plant] and [stop_time] keys are their configs' field names.
                plant=PlantConfig(**p),
                stop_time=StopTimeConfig(**st),
                safety=SafetyConfig(
                    t_r=s["reaction_time"],
                    xi=s["xi"],
                    r_v=s["r_v"],
                    v_h=s["v_h"],
                    zones=self.zones(robot),
                ),
                human=human,
                supervisor=SupervisorConfig(
                    t_ramp=s["restart_time"], hysteresis=s["restart_hysteresis"], t_n=self.t_n
                ),
            )
        except ValueError as e:  # keys each in range, together impossible
            raise ConfigError(str(e)) from None
        from rssm_jax.safety import check_zones

        try:
            check_zones(robot, sim.safety)
        except ValueError as e:
            raise ConfigError(f"robot.zones: {e}") from None
        return sim


def _split_set(item: str) -> tuple[str, str, Any]:
    """(table, key, value) of a ``--set`` ``"table.key=value"``."""
    key, eq, text = item.partition("=")
    table, _, name = key.strip().partition(".")
    if not eq or not table or not name:
        raise ConfigError(f"--set {item!r}: expected table.key=value, e.g. human.speed=1.3")
    return table, name, _toml_value(text)


def _toml_value(text: str):
    """A ``--set`` value read as TOML (1.3, [1.0, 1.3], true, "x"), else as a number
    (.5), else the text itself."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        try:
            return float(text)
        except ValueError:
            return text


def _point_text(point: dict) -> str:
    return ", ".join(f"{k} = {json.dumps(v)}" for k, v in point.items()) or "(no sweep)"


def _model_files(path: str) -> list[str]:
    """The model file and, for MJCF, every file its ``<include>`` elements bring in."""
    import xml.etree.ElementTree as ET

    files, todo = [], [path]
    while todo:
        p = todo.pop()
        if p in files or not os.path.isfile(p):
            continue
        files.append(p)
        try:
            root = ET.parse(p).getroot()
        except ET.ParseError:
            continue  # MuJoCo's own message comes when the model is built
        here = os.path.dirname(p)
        todo += [os.path.join(here, el.get("file", "")) for el in root.iter("include")]
    return files


def parse_config(raw: dict, root: str = ".") -> StudyConfig:
    """Validates a dict of tables (as read from TOML); fills defaults."""
    if not isinstance(raw, dict):
        raise ConfigError(f"config: expected tables, got {type(raw).__name__}")
    for table in raw:
        if table not in SCHEMA and table != "sweep":
            raise ConfigError(
                f"[{table}]: unknown table; allowed: {sorted(SCHEMA)} and [sweep]"
            )
        if table == "sweep":
            continue
        if not isinstance(raw[table], dict):
            raise ConfigError(f"[{table}]: expected a table, got {raw[table]!r}")
        for key in raw[table]:
            if key not in SCHEMA[table]:
                raise ConfigError(f"{table}.{key}: unknown key; allowed: {sorted(SCHEMA[table])}")
    values, defaults = {}, _defaults()
    for table, keys in SCHEMA.items():
        given = raw.get(table, {})
        values[table] = {
            key: _check(table, key, given[key], spec) if key in given else defaults[table][key]
            for key, (_, spec) in keys.items()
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
    if "sweep" in raw:
        values["sweep"] = _parse_sweep(raw["sweep"])
    cfg = StudyConfig(values, root)
    if cfg.axes:  # each point's keys in range together (v_h below speed, t_min, ...)
        for point in cfg.points():
            cfg.variant(point)
    return cfg


def load_config(path: str | os.PathLike, overrides=()) -> StudyConfig:
    """Reads and validates a TOML study config; a missing file or bad TOML is a ConfigError.

    overrides: ``"table.key=value"`` strings (the CLI's ``--set``), each replacing one key
    before validation; the value is read as TOML (``1.3``, ``[1.0, 1.3]``, ``true``), else
    taken as a string. ``sweep.table.key=[...]`` sets a sweep axis."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ConfigError(f"{path}: no such config file")
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None
    plain = []  # the keys set outside [sweep]
    for item in overrides:
        table, name, value = _split_set(item)
        raw.setdefault(table, {})
        if not isinstance(raw[table], dict):
            raise ConfigError(f"--set {item!r}: [{table}] is not a table")
        if table == "sweep":  # "sweep.human.speed" and a [sweep] human.speed are one axis
            raw[table] = {k: v for k, v in _flat(raw[table]).items() if k != name}
        raw[table][name] = value
        plain += [(item, f"{table}.{name}")] if table != "sweep" else []
    swept = set(_flat(raw.get("sweep", {})) if isinstance(raw.get("sweep"), dict) else ())
    for item, key in plain:
        if key in swept:
            raise ConfigError(
                f"--set {item!r}: {key} is swept, so every point sets it; give its axis with "
                f"--set 'sweep.{key}=[...]'"
            )
    return parse_config(raw, os.path.dirname(os.path.abspath(path)))
