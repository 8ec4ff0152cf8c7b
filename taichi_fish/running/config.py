"""Run configuration: schema, defaults, validation, TOML in and out.

Every key has a type, a default, a range and a line of documentation in :data:`SCHEMA`; the
CLI's ``config --defaults`` prints it. Validation happens before any work: unknown keys, wrong
types and out-of-range values raise :class:`ConfigError` naming ``section.key``, the value and
the allowed range, every problem at once (one line each, ``ConfigError.problems``). The
resolved config (every default filled in) is written next to a run's results.
"""

from __future__ import annotations

import copy
import json
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from ..base.backend import ARCHS
from ..base.errors import BadFileError, ConfigError
from ..steering.law import Param, check_camber, law_params, make_law, resolve_law
from ..steering.laws import BUILTIN


@dataclass(frozen=True)
class Key:
    default: Any
    kind: type | tuple  # float, int, str, bool, or ("list", float, n)
    doc: str
    check: Callable[[Any], bool] | None = None
    allowed: str = ""  # the range, in words, for error messages
    choices: tuple[str, ...] = ()


def _positive(x) -> bool:
    return x > 0


def _nonneg(x) -> bool:
    return x >= 0


def _law_key(p: Param) -> Key:
    """A steering law's parameter as a schema key."""
    return Key(p.default, p.kind, p.doc, p.check, p.allowed)


#: [controller] keys of every law: the sensor's noise, not the law's
SENSOR_KEYS = ("noise_std", "seed")

GAIT_KINDS = ("forward", "turning", "source_seeking", "path_following")
FIELD_KINDS = ("quadratic", "path", "gaussian", "grid")
MISSION_KINDS = ("static", "waypoints", "moving")  # steering.missions.MISSION_KINDS

SCHEMA: dict[str, dict[str, Key]] = {
    "foil": {
        "r_c": Key(1.0, float, "circle radius r_c (length unit)", _positive, "> 0"),
        "mu": Key(0.74, float, "Joukowski thickness parameter mu", lambda x: 0 < x < 1, "in (0, 1)"),
        "fluid_density": Key(1.0, float, "fluid density rho", _positive, "> 0"),
        "body_density": Key(1.0, float, "body density rho_b (rho_b = rho: neutrally buoyant)",
                            _positive, "> 0"),
    },
    "shedding": {
        "enabled": Key(True, bool, "shed vortices from the trailing edge (false: potential flow only)"),
        "interval": Key(0.005, float, "time between sheds Delta t_s (a whole multiple of dt)",
                        _positive, "> 0"),
        "placement": Key(1.5, float, "lambda: new vortex at lambda (alpha - zeta_c) in the circle plane",
                         lambda x: x > 1, "> 1"),
    },
    "integrator": {
        "dt": Key(0.001, float, "RK4 time step", _positive, "> 0"),
        "resolve_fraction": Key(0.5, float, "redo a step in substeps when it moves a vortex toward "
                                "or away from the body by more than this fraction of its gap "
                                "(0: only on NaN/Inf)", _nonneg, ">= 0"),
        "refinement": Key("local", str, "how such a step is redone: local (substep the body and "
                          "the vortices within 2 r_c of its centre; the far wake takes the full step) | "
                          "full (substep everything)", choices=("local", "full")),
    },
    "gait": {
        "kind": Key("forward", str, "shape input: " + " | ".join(GAIT_KINDS), choices=GAIT_KINDS),
        "a": Key(0.1, float, "flapping amplitude a of zeta_y = a sin(omega t) + beta", _nonneg,
                 ">= 0"),
        "omega": Key(15.0, float, "flapping frequency omega (rad per time unit)", _positive, "> 0"),
        "beta": Key(0.0, float, "camber offset beta (turning gait; 0 for forward)"),
    },
    # the keys of the default law ("paper"); another law brings its own (see _controller_keys)
    "controller": {
        "law": Key("paper", str, "steering law: " + " | ".join(BUILTIN) + " | package.module:Class "
                   "(docs/steering.md; each law's keys: config --defaults)"),
        **{k: _law_key(p) for k, p in law_params(BUILTIN["paper"]).items()},
        "noise_std": Key(0.0, float, "std of Gaussian noise on the measured J", _nonneg, ">= 0"),
        "seed": Key(0, int, "seed of the measurement noise", _nonneg, ">= 0"),
    },
    "field": {
        "kind": Key("quadratic", str, "signal field: " + " | ".join(FIELD_KINDS), choices=FIELD_KINDS),
        "q_r": Key(10.2, float, "quadratic field J = -q_r |p - target|^2", _positive, "> 0"),
        "target": Key([10.0, 10.0], ("list", float, 2), "source position [x, y]"),
        "sigma": Key(5.0, float, "Gaussian plume width", _positive, "> 0"),
        "peak": Key(1.0, float, "Gaussian plume peak", _positive, "> 0"),
        "file": Key("", str, "grid field: .npy file with J[iy, ix] (relative to the config file)"),
        "extent": Key([0.0, 1.0, 0.0, 1.0], ("list", float, 4),
                      "grid field extent [xmin, xmax, ymin, ymax]"),
    },
    "mission": {
        "kind": Key("static", str, "where the source is over time (docs/missions.md): static (the "
                    "[field] target) | waypoints (J centred on each of mission.waypoints in turn) | "
                    "moving (the [field] target moving at mission.velocity); source_seeking only",
                    choices=MISSION_KINDS),
        "waypoints": Key([], "points", "waypoints [[x, y], ...], visited in order (kind = 'waypoints')"),
        "radius": Key(2.0, float, "the next waypoint becomes active when the nose is within this "
                      "distance of the active one", _positive, "> 0"),
        "velocity": Key([0.0, 0.0], ("list", float, 2), "velocity [vx, vy] of the source "
                        "(kind = 'moving'): target(t) = field.target + velocity t"),
    },
    "solver": {
        "summation": Key("direct", str, "vortex sums: auto | direct | fast",
                         choices=("auto", "direct", "fast")),
        "tolerance": Key(1e-10, float, "relative accuracy of fast summation",
                         lambda x: 0 < x < 1, "in (0, 1)"),
    },
    "wake": {
        "blob": Key(0.0, float, "Krasny blob radius delta (circle plane); 0: point vortices",
                    _nonneg, ">= 0"),
        "merge": Key(False, bool, "merge close same-sign vortices of the far wake"),
        "merge_distance": Key(20.0, float, "only vortices farther than this from the body merge "
                              "(units of r_c)", _positive, "> 0"),
        "merge_tolerance": Key(1e-8, float, "bound on the velocity error a merge may cause at the "
                               "body", _positive, "> 0"),
    },
    "drag": {  # MODEL.md section 10, an extension (not in the paper): every coefficient 0 is off
        "k_t": Key(0.0, float, "extension, not in the paper: linear drag along the chord, "
                   "F_t = -(k_t + c_t |v_cm|) v_t on the centroid velocity (0: the paper's ideal "
                   "fluid)", _nonneg, ">= 0"),
        "k_n": Key(0.0, float, "linear drag across the chord, F_n = -(k_n + c_n |v_cm|) v_n",
                   _nonneg, ">= 0"),
        "c_t": Key(0.0, float, "quadratic drag along the chord (times |v_cm|)", _nonneg, ">= 0"),
        "c_n": Key(0.0, float, "quadratic drag across the chord (times |v_cm|)", _nonneg, ">= 0"),
        "k_r": Key(0.0, float, "linear rotational drag, tau = -(k_r + c_r |Omega|) Omega about "
                   "the centroid", _nonneg, ">= 0"),
        "c_r": Key(0.0, float, "quadratic rotational drag (times |Omega|)", _nonneg, ">= 0"),
    },
    "start": {
        "x": Key(0.0, float, "x of the body-frame origin at t = 0 (the fish starts at rest)"),
        "y": Key(0.0, float, "y of the body-frame origin at t = 0"),
        "theta": Key(0.0, float, "heading theta at t = 0 (rad; 0: nose toward +x)"),
    },
    "run": {
        "t_end": Key(2.0, float, "simulated time to run", _positive, "> 0"),
        "arch": Key("cpu", str, "Taichi arch: cpu | cuda | vulkan | metal | ...",
                    choices=ARCHS),
    },
    "output": {
        "every": Key(0.0, float, "seconds between trajectory rows (0: every step)", _nonneg, ">= 0"),
        "frames": Key(6, int, "foils drawn along the path in trajectory.png", _nonneg, ">= 0"),
        "snapshot_every": Key(0.5, float, "seconds between flow snapshots for render/animate (0: off)",
                              _nonneg, ">= 0"),
        "checkpoint_every": Key(1.0, float, "seconds between checkpoints for resume (0: only at the end)",
                                _nonneg, ">= 0"),
        "forces": Key(True, bool, "record the force, torque and power on the body from the surface "
                      "pressure (trajectory columns Fx, Fy, torque, power; shed impulses in "
                      "diagnostics.csv; forces.png)"),
    },
}


def defaults() -> dict[str, dict[str, Any]]:
    """Every section with every key at its default.

    >>> d = defaults()
    >>> d["foil"]["mu"], d["integrator"]["dt"], d["gait"]["kind"]
    (0.74, 0.001, 'forward')
    """
    return {s: {k: copy.deepcopy(key.default) for k, key in keys.items()} for s, keys in SCHEMA.items()}


def _coerce(section: str, name: str, key: Key, value: Any) -> Any:
    where = f"{section}.{name}"
    kind = key.kind
    if kind == "points":  # [[x, y], ...], any number of them
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} must be a list of [x, y] points, got {value!r}")
        point = Key([0.0, 0.0], ("list", float, 2), "")
        return [_coerce(section, f"{name}[{i}]", point, v) for i, v in enumerate(value)]
    if isinstance(kind, tuple):  # ("list", float, n)
        _, item, n = kind
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise ConfigError(f"{where} must be a list of {n} numbers, got {value!r}")
        return [_coerce(section, f"{name}[{i}]", Key(0.0, item, ""), v) for i, v in enumerate(value)]
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} must be a number, got {type(value).__name__} {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{where} must be finite, got {value!r}")
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, got {type(value).__name__} {value!r}")
    elif kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {value!r}")
    elif kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {type(value).__name__} {value!r}")
    if key.choices and value not in key.choices:
        raise ConfigError(f"{where} = {value!r} is not allowed; choose one of: "
                          + ", ".join(key.choices))
    if key.check is not None and not key.check(value):
        raise ConfigError(f"{where} must be {key.allowed}, got {value!r}")
    return value


def resolve(user: Mapping[str, Any] | None = None, base_dir: str | os.PathLike | None = None
            ) -> dict[str, dict[str, Any]]:
    """Fill defaults into ``user`` and validate everything; returns a new nested dict.

    ``base_dir`` is where relative paths (``field.file``) are resolved from. Every problem is
    collected first and raised together as one :class:`ConfigError` (``.problems``: one line
    each), so a config with three mistakes is fixed in one go.

    >>> resolve({"gait": {"a": 0.2}})["gait"]["a"], resolve({})["gait"]["omega"]
    (0.2, 15.0)
    >>> try:
    ...     resolve({"foil": {"mu": 1.5}, "integrator": {"dt": -1}})
    ... except ConfigError as err:
    ...     for line in err.problems:
    ...         print(line)
    foil.mu must be in (0, 1), got 1.5
    integrator.dt must be > 0, got -1.0
    """
    cfg, problems = validate(user, base_dir)
    if problems:
        raise ConfigError(problems=problems)
    return cfg


def validate(user: Mapping[str, Any] | None = None, base_dir: str | os.PathLike | None = None
             ) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """(resolved config, every problem found), without raising: :func:`resolve` without the
    raise, for callers that gather problems from several configs (e.g. a sweep file).

    A key with a problem keeps its default in the returned config, and the rules that tie it to
    other keys are skipped (they would only repeat the same mistake).
    """
    cfg = defaults()
    problems: list[str] = []
    bad: set[str] = set()
    if not isinstance(user, Mapping) and user is not None:
        return cfg, [f"a config must be a table of sections, got {type(user).__name__}"]
    for section, values in dict(user or {}).items():
        if section not in SCHEMA:
            problems.append(f"unknown section [{section}]; allowed: " + ", ".join(SCHEMA))
            continue
        if not isinstance(values, Mapping):
            problems.append(f"[{section}] must be a table of keys, got {values!r}")
            bad.update(f"{section}.{k}" for k in SCHEMA[section])
            continue
        if section == "controller":
            _validate_controller(values, cfg, problems, bad)
            continue
        for name, value in values.items():
            if name not in SCHEMA[section]:
                problems.append(f"unknown key {section}.{name}; allowed in [{section}]: "
                                + ", ".join(SCHEMA[section]))
                continue
            try:
                cfg[section][name] = _coerce(section, name, SCHEMA[section][name], value)
            except ConfigError as exc:
                problems.append(str(exc))
                bad.add(f"{section}.{name}")
    problems += _check_cross(cfg, bad)
    if cfg["field"]["file"] and base_dir is not None and not os.path.isabs(cfg["field"]["file"]):
        cfg["field"]["file"] = str(Path(base_dir) / cfg["field"]["file"])
    return cfg, problems


def _controller_keys(spec: str) -> dict[str, Key]:
    """The schema of ``[controller]`` for law ``spec``: law, the law's parameters, the sensor's
    noise keys. Raises ConfigError for a law that cannot be found (see ``resolve_law``)."""
    if spec == "paper":
        return SCHEMA["controller"]
    keys = {"law": SCHEMA["controller"]["law"]}
    for k, p in law_params(resolve_law(spec)).items():
        keys[k] = _law_key(p)
    return {**keys, **{k: SCHEMA["controller"][k] for k in SENSOR_KEYS}}


def _validate_controller(values: Mapping[str, Any], cfg: dict, problems: list[str],
                         bad: set[str]) -> None:
    """``[controller]``: its keys are the chosen law's (unknown or out-of-range ones are named
    with the law), plus the sensor's noise keys."""
    spec = values.get("law", "paper")
    try:
        spec = _coerce("controller", "law", SCHEMA["controller"]["law"], spec)
        schema = _controller_keys(spec)
    except ConfigError as exc:  # no law: check only the sensor's keys
        problems.append(str(exc))
        bad.update(f"controller.{k}" for k in values if k not in SENSOR_KEYS)
        bad.add("controller.law")
        schema = {k: SCHEMA["controller"][k] for k in SENSOR_KEYS}
        spec = None
    else:
        cfg["controller"] = {k: copy.deepcopy(key.default) for k, key in schema.items()}
        cfg["controller"]["law"] = spec
    for name, value in values.items():
        if name == "law":
            continue
        if name not in schema:
            if spec is not None:
                problems.append(f"unknown key controller.{name} for law {spec!r}; allowed in "
                                "[controller]: " + ", ".join(schema))
            continue
        key = schema[name]
        if spec is not None and name not in SENSOR_KEYS and key.allowed:
            key = Key(key.default, key.kind, key.doc, key.check, f"{key.allowed} for law {spec!r}")
        try:
            cfg["controller"][name] = _coerce("controller", name, key, value)
        except ConfigError as exc:
            problems.append(str(exc))
            bad.add(f"controller.{name}")


def _check_cross(cfg: dict[str, dict[str, Any]], bad: set[str] = frozenset()) -> list[str]:
    """Rules that tie keys together (MODEL.md section 2: |zeta_y| < r_c at all times); a rule
    is skipped when one of its keys is already reported in ``bad``. Returns the problems."""
    problems: list[str] = []

    def ok(*keys: str) -> bool:
        return not bad.intersection(keys)

    r_c = cfg["foil"]["r_c"]
    g = cfg["gait"]
    if ok("gait.kind", "gait.beta") and g["kind"] == "forward" and g["beta"] != 0.0:
        problems.append(f"gait.beta must be 0 for kind = 'forward' (use kind = 'turning'), "
                        f"got {g['beta']}")
    elif g["kind"] in ("forward", "turning"):
        reach = g["a"] + abs(g["beta"])
        if ok("gait.kind", "gait.a", "gait.beta", "foil.r_c") and not reach < r_c:
            problems.append(f"gait.a + |gait.beta| must be < foil.r_c = {r_c} so |zeta_y| < r_c, "
                            f"got {reach}")
    elif ok("gait.kind", "gait.a", "gait.omega", "foil.r_c", "controller.law",
            *(f"controller.{k}" for k in cfg["controller"])):
        # the law's own bound on |zeta_y| (for the paper's law a + beta_max)
        try:
            problem = check_camber(make_law(cfg["controller"], g), r_c)
        except ConfigError as exc:
            problem = str(exc)
        if problem:
            problems.append(problem)
    dt = cfg["integrator"]["dt"]
    if cfg["shedding"]["enabled"] and ok("shedding.enabled", "shedding.interval", "integrator.dt"):
        from ..model.simulation import shed_steps

        try:
            shed_steps(cfg["shedding"]["interval"], dt)
        except ValueError as exc:
            problems.append(str(exc))
    if (ok("wake.blob", "solver.summation") and cfg["wake"]["blob"] > 0
            and cfg["solver"]["summation"] != "direct"):
        problems.append("wake.blob > 0 needs solver.summation = 'direct' (the fast summation "
                        "sums point vortices)")
    if ok("integrator.dt", "run.t_end") and dt > cfg["run"]["t_end"]:
        problems.append(f"integrator.dt = {dt} must not exceed run.t_end = {cfg['run']['t_end']}")
    if (ok("gait.kind", "field.kind") and g["kind"] in ("source_seeking", "path_following")
            and cfg["field"]["kind"] == "grid"):
        if ok("field.file") and not cfg["field"]["file"]:
            problems.append("field.file must name a .npy file for field.kind = 'grid'")
        ext = cfg["field"]["extent"]
        if ok("field.extent") and not (ext[0] < ext[1] and ext[2] < ext[3]):
            problems.append(f"field.extent must be [xmin, xmax, ymin, ymax] with xmin < xmax and "
                            f"ymin < ymax, got {ext}")
    problems += _check_mission(cfg, ok)
    return problems


def _check_mission(cfg: dict[str, dict[str, Any]], ok: Callable[..., bool]) -> list[str]:
    """``[mission]`` against the gait and the field: a mission moves a source (steering.missions)."""
    m, kind, problems = cfg["mission"], cfg["mission"]["kind"], []
    if not ok("mission.kind"):
        return problems
    if kind != "static":
        if ok("gait.kind") and cfg["gait"]["kind"] != "source_seeking":
            problems.append(f"mission.kind = {kind!r} needs gait.kind = 'source_seeking', "
                            f"got {cfg['gait']['kind']!r}")
        elif ok("field.kind") and cfg["field"]["kind"] not in ("quadratic", "gaussian"):
            problems.append(f"mission.kind = {kind!r} needs field.kind = 'quadratic' or 'gaussian' "
                            f"(a source to move), got {cfg['field']['kind']!r}")
    if ok("mission.waypoints"):
        if kind == "waypoints" and not m["waypoints"]:
            problems.append("mission.waypoints must hold at least one [x, y] for mission.kind = 'waypoints'")
        elif kind != "waypoints" and m["waypoints"]:
            problems.append(f"mission.waypoints is set but mission.kind = {kind!r}: set "
                            "mission.kind = 'waypoints' or remove mission.waypoints")
    if ok("mission.velocity") and kind != "moving" and any(m["velocity"]):
        problems.append(f"mission.velocity is set but mission.kind = {kind!r}: set "
                        "mission.kind = 'moving' or remove mission.velocity")
    return problems


def law_defaults_text() -> str:
    """Every built-in law's ``[controller]`` keys with default, doc and range, as TOML comments
    (``config --defaults`` prints them under the defaults)."""
    lines = ["# [controller] keys of the other built-in laws (docs/steering.md); each law takes its",
             "# own keys plus noise_std and seed. A user's law (law = \"package.module:Class\")",
             "# declares its keys in its class attribute params (taichi_fish.steering.law)."]
    for name, cls in BUILTIN.items():
        if name == "paper":
            continue
        lines.append(f"# law = {name!r}" + (f": {cls.__doc__.strip().splitlines()[0]}"
                                            if cls.__doc__ else ""))
        for k, p in law_params(cls).items():
            rng = f" [{p.allowed}]" if p.allowed else ""
            lines.append(f"#   {f'{k} = {_toml_value(p.default)}':<30} # {p.doc}{rng}")
    return "\n".join(lines) + "\n"


def load(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """Read and resolve a TOML config file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise BadFileError(path, f"cannot be read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BadFileError(path, f"is not UTF-8 text (byte {exc.start}: {raw[exc.start:exc.start + 1]!r}); "
                                 "save it as UTF-8") from None
    try:
        user = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path} is not valid TOML: {exc}") from None
    cfg, problems = validate(user, base_dir=path.parent)
    if problems:
        raise ConfigError(problems=problems, where=path)
    return cfg


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def dumps(cfg: Mapping[str, Mapping[str, Any]], with_docs: bool = False) -> str:
    """The config as TOML text (round-trips through :func:`resolve`).

    >>> print(dumps({"gait": {"kind": "turning", "beta": 0.1}}))
    [gait]
    kind = "turning"
    beta = 0.1
    <BLANKLINE>
    >>> cfg = resolve({"gait": {"a": 0.2}})
    >>> resolve(tomllib.loads(dumps(cfg))) == cfg
    True
    """
    lines: list[str] = []
    for section, values in cfg.items():
        lines.append(f"[{section}]")
        for name, value in values.items():
            line = f"{name} = {_toml_value(value)}"
            if with_docs and section in SCHEMA and name in SCHEMA[section]:
                key = SCHEMA[section][name]
                rng = f" [{key.allowed}]" if key.allowed else ""
                line = f"{line:<32} # {key.doc}{rng}"
            lines.append(line)
        lines.append("")
    return "\n".join(lines)
