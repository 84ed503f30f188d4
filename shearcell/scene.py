"""Scenes: load, validate against ``config/scene.schema.yaml``, fill defaults, derive parameters.

A scene is a short YAML document (see the schema for every field). Validation happens before
anything runs; a bad scene raises :class:`SceneError` whose message names the field, the value and
what is allowed. Nothing from a scene reaches a deck except validated numbers and keywords from
fixed sets (the name is pattern-checked and never written into a deck).

Derived quantities (natural units d = 1, rho = 1, stress unit P):
  gamma_dot = I sqrt(P/rho)/d when I is given, and I = gamma_dot d sqrt(rho/P) otherwise.
"""
from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from .analysis.errors import ShearcellError
from .analysis.contact import ContactLaw, grain_volume
from .resources import schema

# Observables that need the contact dump, and those that need the grain dump (with what columns).
CONTACT_OBSERVABLES = {"rheology", "structure", "decomposition", "correlations",
                       "force_distribution", "virial_check"}
GRAIN_OBSERVABLES = {"rheology", "decomposition", "accelerations"}
FORCE_OBSERVABLES = {"accelerations"}


class SceneError(ShearcellError, ValueError):
    """A scene (or config) that cannot be used; the message says where and what was expected."""


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads 1e4 and 1e-3 as floats (YAML 1.1 would make them strings)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                    |[-+]?\.(?:inf|Inf|INF)
                    |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def _construct_mapping(loader, node, deep=False):
    """A mapping whose keys are all different (YAML allows repeats: the last would win silently)."""
    seen: dict = {}
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge" or not isinstance(key_node, yaml.ScalarNode):
            continue
        key = key_node.value
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (first at line {seen[key] + 1}); give each field once",
                key_node.start_mark)
        seen[key] = key_node.start_mark.line
    return yaml.SafeLoader.construct_mapping(loader, node, deep)


_Loader.add_constructor("tag:yaml.org,2002:map", lambda loader, node: _yaml_map(loader, node))

if hasattr(yaml, "CSafeLoader"):   # the same loader on libyaml's parser (fast); PyYAML's gives the messages
    class _CLoader(yaml.CSafeLoader):
        pass
    _CLoader.yaml_implicit_resolvers = _Loader.yaml_implicit_resolvers
    _CLoader.add_constructor("tag:yaml.org,2002:map", lambda loader, node: _yaml_map(loader, node))
else:   # pragma: no cover - PyYAML without libyaml
    _CLoader = _Loader


def _yaml_map(loader, node):
    data: dict = {}
    yield data
    data.update(_construct_mapping(loader, node))


# Limits of a scene or config file: far above any real one, far below what hangs or exhausts memory.
MAX_BYTES = 256 * 1024
MAX_ALIASES = 64
MAX_DEPTH = 32
MAX_NODES = 200_000
#: YAML events (scalars, starts and ends of mappings and sequences) of one file: the largest config
#: of this project has 701 (config/stability.yaml); parsing 10^5 takes minutes on a loaded machine
MAX_EVENTS = 10_000
_EventLoader = _CLoader


def _limits(text: str, source: str) -> None:
    """Refuse deep nesting, many values and many aliases from the event stream (before anything is
    composed); libyaml's scan first, PyYAML's where libyaml stops (its messages are PyYAML's)."""
    try:
        _scan(text, source, _EventLoader)
    except yaml.YAMLError:
        if _EventLoader is _Loader:
            raise
        _scan(text, source, _Loader)


def _scan(text: str, source: str, loader) -> None:
    depth = aliases = 0
    for count, ev in enumerate(yaml.parse(text, Loader=loader)):
        if count >= MAX_EVENTS:
            raise SceneError(f"{source}: line {ev.start_mark.line + 1}: more than {MAX_EVENTS} values; a scene "
                             "or config is a short text file")
        if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise SceneError(f"{source}: line {ev.start_mark.line + 1}: nested more than {MAX_DEPTH} levels deep")
        elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
        elif isinstance(ev, yaml.AliasEvent):
            aliases += 1
            if aliases > MAX_ALIASES:
                raise SceneError(f"{source}: line {ev.start_mark.line + 1}: more than {MAX_ALIASES} aliases (*name)")


def _expanded_size(node, source: str) -> None:
    """Refuse a document whose aliases expand to more than MAX_NODES nodes (an alias bomb)."""
    size: dict[int, int] = {}
    stack = [(node, False)]
    while stack:   # post-order walk of the node graph, each shared node sized once
        n, done = stack.pop()
        if id(n) in size:
            continue
        children = ([c for pair in n.value for c in pair] if isinstance(n, yaml.MappingNode)
                    else list(n.value) if isinstance(n, yaml.SequenceNode) else [])
        if done:
            size[id(n)] = 1 + sum(size[id(c)] for c in children)
            if size[id(n)] > MAX_NODES:
                raise SceneError(f"{source}: line {n.start_mark.line + 1}: aliases expand this to more than "
                                 f"{MAX_NODES} values")
        else:
            stack.append((n, True))
            stack.extend((c, False) for c in children if id(c) not in size)


def _compose(text: str, source: str, loader_class) -> Any:
    loader = loader_class(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node, source)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def load_yaml(path: str | Path) -> Any:
    """Read a scene or config file safely: at most MAX_BYTES, UTF-8, nesting, aliases and their
    expansion limited, no repeated key, every number finite, every string on one line. YAML
    numbers are read float-friendly (1e4 is a number). Errors name the file and line or field."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
    except OSError as exc:
        raise SceneError(f"{path}: cannot read ({exc.strerror})") from None
    if len(raw) > MAX_BYTES:
        raise SceneError(f"{path}: {path.stat().st_size} bytes, larger than {MAX_BYTES // 1024} KiB; a scene or "
                         "config is a short text file")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise SceneError(f"{path}: line {line}: byte {raw[exc.start:exc.start + 1]!r} is not UTF-8 "
                         "(scenes and configs are UTF-8 text)") from None
    source = str(path)
    try:
        _limits(text, source)
        try:
            data = _compose(text, source, _CLoader)
        except yaml.YAMLError:
            if _CLoader is _Loader:
                raise
            data = _compose(text, source, _Loader)   # PyYAML's message (libyaml's are terser)
    except yaml.reader.ReaderError as exc:   # a character YAML does not allow, before any token
        line = text[:exc.position].count("\n") + 1
        raise SceneError(f"{path}: line {line}: character #x{exc.character:04x} is not allowed in YAML "
                         "(scenes and configs are printable UTF-8 text)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}:" if mark else ""
        raise SceneError(f"{path}:{where} not valid YAML ({getattr(exc, 'problem', exc)})") from None
    check_values(data, source)
    return data


def check_workflow_configfiles(paths) -> None:
    """Read again, with :func:`load_yaml`, every config file a workflow was given (Snakemake's
    ``workflow.configfiles``: ``--configfile`` and the ``configfile:`` directive), which Snakemake
    reads with a loader that lets a repeated key take the last value and expands aliases when the
    schema validation prints a value. A SceneError names the file and line; the config itself is
    Snakemake's (this only refuses)."""
    for path in paths:
        load_yaml(path)


def check_values(data: Any, source: str) -> None:
    """Every number finite and every string free of line breaks and control characters."""
    stack = [("", data)]
    while stack:
        where, v = stack.pop()
        if isinstance(v, dict):
            stack.extend((f"{where}.{k}" if where else str(k), x) for k, x in v.items())
        elif isinstance(v, list):
            stack.extend((f"{where}.{i}", x) for i, x in enumerate(v))
        elif isinstance(v, float) and not math.isfinite(v):
            raise SceneError(f"{source}: field '{where or '(top level)'}': {v} is not a finite number")
        elif isinstance(v, str) and _CONTROL.search(v):
            raise SceneError(f"{source}: field '{where or '(top level)'}': {v!r} contains a line break or "
                             "control character (text fields are one line)")


_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def _with_defaults(validator_class):
    validate_properties = validator_class.VALIDATORS["properties"]

    def set_defaults(validator, properties, instance, sub_schema):
        if isinstance(instance, dict):
            for prop, sub in properties.items():
                if "default" in sub and prop not in instance:
                    instance[prop] = copy.deepcopy(sub["default"])
        yield from validate_properties(validator, properties, instance, sub_schema)

    return jsonschema.validators.extend(validator_class, {"properties": set_defaults})


_DefaultFilling = _with_defaults(jsonschema.Draft7Validator)


def _field(error: jsonschema.ValidationError) -> str:
    path = ".".join(str(p) for p in error.absolute_path)
    return path or "(top level)"


def format_error(error: jsonschema.ValidationError, source: str) -> str:
    """One line: source, field, what is wrong, what is allowed."""
    field = _field(error)
    allowed = error.schema.get("description") if isinstance(error.schema, dict) else None
    if error.validator == "additionalProperties":
        extra = sorted(set(error.instance) - set(error.schema.get("properties", {})))
        known = ", ".join(sorted(error.schema.get("properties", {})))
        return f"{source}: unknown field {', '.join(repr(e) for e in extra)} in {field}; known fields: {known}"
    if error.validator == "required":
        missing = error.message.split("'")[1] if "'" in error.message else error.message
        sub = error.schema.get("properties", {}).get(missing, {})
        hint = f" ({sub['description']})" if "description" in sub else ""
        where = f"{field}." if field != "(top level)" else ""
        return f"{source}: missing field '{where}{missing}'{hint}"
    msg = f"{source}: field '{field}': {error.message}"
    if allowed:
        msg += f"; allowed: {allowed}"
    return msg


def validate(data: Any, source: str, schema_name: str = "scene") -> dict:
    """Validate ``data`` against a schema, fill defaults in place, return it; raise SceneError."""
    if not isinstance(data, dict):
        raise SceneError(f"{source}: expected a mapping of fields, got {type(data).__name__}")
    check_values(data, source)
    validator = _DefaultFilling(schema(schema_name))
    errors = sorted(validator.iter_errors(data), key=lambda e: list(e.absolute_path))
    if errors:
        raise SceneError("\n".join(format_error(e, source) for e in errors))
    return data


def load_config(paths: str | Path | list, overrides: dict | None = None) -> dict:
    """A sweep config read by :func:`load_yaml` (1e4 is a number; a repeated key is refused) and
    validated against the config schema, defaults filled. Several files: each later one updates
    the earlier ones, mapping by mapping (as Snakemake's ``--configfile a b``), then ``overrides``
    (Snakemake's ``--config key=value``). The one loader of every config: the CLI and the Snakefile."""
    files = [paths] if isinstance(paths, (str, Path)) else list(paths)
    data: dict = {}

    def update(base: dict, over: dict) -> None:
        for k, v in over.items():
            if isinstance(v, dict) and isinstance(base.get(k), dict):
                update(base[k], v)
            else:
                base[k] = copy.deepcopy(v)

    for f in files:
        one = load_yaml(f)
        if not isinstance(one, dict):
            raise SceneError(f"{f}: expected a mapping of fields, got {type(one).__name__}")
        update(data, one)
    update(data, dict(overrides or {}))
    return validate(data, ", ".join(map(str, files)) or "<config>", "config")


def _check_loading(loading: dict, source: str) -> None:
    proto = loading["protocol"]
    given = {k for k in ("I", "gamma_dot", "nu") if k in loading}
    if "barostat_every" in loading and (proto != "pressure" or loading.get("control", "barostat") != "barostat"):
        raise SceneError(f"{source}: field 'loading.barostat_every' is for protocol 'pressure' with control "
                         f"'barostat' (this scene: protocol '{proto}'"
                         + (f", control '{loading.get('control')}'" if proto == "pressure" else "") + ")")
    if proto == "pressure":
        if "nu" in given:
            raise SceneError(f"{source}: field 'loading.nu' is for protocol 'volume'; "
                             "protocol 'pressure' takes P with I or gamma_dot")
        if given == {"I", "gamma_dot"}:
            raise SceneError(f"{source}: fields 'loading.I' and 'loading.gamma_dot': "
                             "give one of them, never both")
        if not given:
            raise SceneError(f"{source}: missing field 'loading.I' or 'loading.gamma_dot' "
                             "(protocol 'pressure' needs the shear rate)")
    else:
        if "I" in given:
            raise SceneError(f"{source}: field 'loading.I' needs a controlled pressure; "
                             "protocol 'volume' takes nu and gamma_dot")
        for k in ("nu", "gamma_dot"):
            if k not in given:
                raise SceneError(f"{source}: missing field 'loading.{k}' (protocol 'volume' needs nu and gamma_dot)")


def _check_geometry(data: dict, given_walls: bool, source: str) -> None:
    """Engine and geometry go together: LIGGGHTS only between walls (it cannot do Lees-Edwards:
    docs/engine-facts.md), YADE only Lees-Edwards (the rest of what YADE can give:
    shearcell.yade.yade_refusals, applied when its deck is rendered), 'walls' settings only with
    geometry 'walls', disk inertia only in LAMMPS."""
    geometry, engine = data.get("geometry", "lees-edwards"), data["engine"]
    if engine == "liggghts" and geometry != "walls":
        raise SceneError(f"{source}: field 'engine' = 'liggghts' with field 'geometry' = {geometry!r}: LIGGGHTS "
                         "runs only geometry 'walls' (it cannot do Lees-Edwards periodicity); "
                         "set geometry: walls, or engine: lammps")
    if engine == "yade" and geometry != "lees-edwards":
        raise SceneError(f"{source}: field 'engine' = 'yade' with field 'geometry' = {geometry!r}: the YADE deck "
                         "runs only geometry 'lees-edwards'; set geometry: lees-edwards, or engine: lammps")
    if given_walls and geometry != "walls":
        raise SceneError(f"{source}: field 'walls' is for geometry 'walls' (geometry is {geometry!r}); "
                         "remove it or set geometry: walls")
    if engine == "liggghts" and data["dimension"] == 2 and data["walls"].get("inertia") == "sphere":
        raise SceneError(f"{source}: field 'engine' = 'liggghts' with field 'walls.inertia' = 'sphere': "
                         "LIGGGHTS 3.8's fix nve/sphere gives 2D grains the inertia of disks (m r^2/2; "
                         "measured, tests/test_liggghts.py) and has no sphere option in 2D; "
                         "set walls.inertia: disk, or engine: lammps")


#: observables a walls run cannot give: its analysis (analysis/walls.py) computes the core's
#: rheology, structure, decomposition, accelerations and P(F) only; LIGGGHTS has no virial dump,
#: and the collision windows and the force correlations are written for the Lees-Edwards box
WALLS_UNSUPPORTED = {
    "collisions": "the fine-resolution collision windows are a Lees-Edwards deck feature",
    "correlations": "C(l) and xi need the minimum image of the sheared periodic box; the walls analysis has no core-restricted correlation",
    "virial_check": "the virial dump is a Lees-Edwards LAMMPS deck feature (LIGGGHTS has none)",
}


def _check_walls_observables(data: dict, source: str) -> None:
    """A walls scene refuses the observables its analysis cannot compute (they would give nothing)."""
    if data.get("geometry", "lees-edwards") != "walls":
        return
    bad = [o for o in data["observables"] if o in WALLS_UNSUPPORTED]
    if bad:
        why = "; ".join(f"'{o}': {WALLS_UNSUPPORTED[o]}" for o in bad)
        raise SceneError(f"{source}: field 'observables' asks for {', '.join(repr(o) for o in bad)} with geometry "
                         f"'walls', which cannot compute {'it' if len(bad) == 1 else 'them'} ({why}); remove "
                         f"{'it' if len(bad) == 1 else 'them'}, or use geometry 'lees-edwards'")


def _check_contact_law(data: dict, source: str) -> None:
    """The contact law must mean one thing in every engine (docs/contact-laws.md).

    LIGGGHTS 3.8's ``tangential history`` compares only the tangential spring with mu_p |F_n| and
    adds the whole dashpot while the spring is below it (|F_t| reached 1.39 mu_p |F_n| in a sliding
    test); LAMMPS's gran/hooke/history caps spring plus dashpot. With friction, the two agree only
    with the tangential dashpot off, so LIGGGHTS refuses a frictional scene that has one.
    """
    c = data["contact"]
    if data["engine"] == "liggghts" and float(c["mu_p"]) > 0 and float(c["gammat_over_gamman"]) > 0:
        raise SceneError(
            f"{source}: field 'contact.gammat_over_gamman' = {c['gammat_over_gamman']:g} with engine 'liggghts' and "
            f"contact.mu_p = {c['mu_p']:g}: LIGGGHTS 3.8 caps only the tangential spring at mu_p |F_n| and adds the "
            "whole tangential dashpot below the cap (|F_t| up to 1.39 mu_p |F_n| measured), while LAMMPS caps spring "
            "plus dashpot, so the scene's law has no exact LIGGGHTS form; set contact.gammat_over_gamman: 0 "
            "(tangential dashpot off: the same law in both engines), or engine: lammps")


def _check_insitu(data: dict, source: str) -> None:
    """output.insitu needs the Lees-Edwards LAMMPS deck and a contact dump to reduce."""
    if not data["output"].get("insitu"):
        return
    if data["engine"] != "lammps" or data.get("geometry", "lees-edwards") != "lees-edwards":
        raise SceneError(f"{source}: field 'output.insitu' is true with engine {data['engine']!r} and geometry "
                         f"{data.get('geometry', 'lees-edwards')!r}: in-situ reductions need the LAMMPS "
                         "Lees-Edwards deck; remove output.insitu")
    if not set(data["observables"]) & CONTACT_OBSERVABLES:
        raise SceneError(f"{source}: field 'output.insitu' is true but no observable of the scene needs "
                         f"contacts (observables: {', '.join(sorted(data['observables'])) or 'none'}): nothing to reduce; remove "
                         "output.insitu")


def _check_target_error(data: dict, source: str) -> None:
    """target_error (adaptive run length) needs its cap, strain.sampling_max, at least
    strain.sampling, and the Lees-Edwards LAMMPS deck; collision windows are placed in a sampling
    stage of known length, so they do not go with it."""
    strain = data["strain"]
    if "target_error" not in data:
        if "sampling_max" in strain:
            raise SceneError(f"{source}: field 'strain.sampling_max' is the cap of an adaptive run; it needs "
                             "field 'target_error' (e.g. target_error: {mu: 0.02}), or remove it")
        return
    if "sampling_max" not in strain:
        raise SceneError(f"{source}: field 'target_error' needs field 'strain.sampling_max' (the largest "
                         "sampling strain, where the run ends whether or not the targets are met)")
    if strain["sampling_max"] < strain["sampling"]:
        raise SceneError(f"{source}: field 'strain.sampling_max' = {strain['sampling_max']:g} is below "
                         f"'strain.sampling' = {strain['sampling']:g} (the least strain sampled before the "
                         "first check); expected sampling <= sampling_max")
    if data["engine"] != "lammps" or data.get("geometry", "lees-edwards") != "lees-edwards":
        raise SceneError(f"{source}: field 'target_error' needs the LAMMPS Lees-Edwards deck (engine lammps, "
                         f"geometry lees-edwards), not engine {data['engine']!r} with geometry "
                         f"{data.get('geometry', 'lees-edwards')!r}")
    if "collisions" in data["observables"]:
        raise SceneError(f"{source}: field 'target_error' with observable 'collisions': the collision "
                         "windows are spread over a sampling stage of known length; give a fixed "
                         "strain.sampling for such a scene (remove target_error and strain.sampling_max)")


def insitu_rank_refusal(scene: "Scene", ranks: int) -> str | None:
    """Why a scene with output.insitu cannot run on ``ranks`` MPI ranks (None if it can)."""
    if not scene.insitu or ranks == 1:
        return None
    return (f"{scene.source}: field 'output.insitu' is true, and in-situ reductions run on one MPI rank "
            f"only (the sums across ranks would need mpi4py), but the run asks for {ranks} ranks "
            "(--np, or the config's mpi_ranks); run it on one rank, or remove output.insitu")


@dataclass(frozen=True)
class Scene:
    """A validated scene with every default filled (``data``) and its derived parameters."""

    data: dict
    source: str = "<scene>"

    @classmethod
    def from_dict(cls, data: dict, source: str = "<scene>") -> "Scene":
        given_walls = isinstance(data, dict) and "walls" in data
        data = copy.deepcopy(data)
        # geometry and walls are left out of a Lees-Edwards scene (its record stays as before)
        if isinstance(data, dict) and data.get("geometry") == "walls" and "walls" not in data:
            data["walls"] = {}
        data = validate(data, source)
        _check_loading(data["loading"], source)
        _check_geometry(data, given_walls, source)
        _check_walls_observables(data, source)
        _check_contact_law(data, source)
        _check_insitu(data, source)
        _check_target_error(data, source)
        return cls(data, source)

    @classmethod
    def from_file(cls, path: str | Path) -> "Scene":
        return cls.from_dict(load_yaml(path), str(path))

    # --- plain fields -------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.data.get("name", "scene")

    @property
    def dimension(self) -> int:
        return int(self.data["dimension"])

    @property
    def N(self) -> int:
        return int(self.data["N"])

    @property
    def protocol(self) -> str:
        return self.data["loading"]["protocol"]

    @property
    def pressure(self) -> float:
        """Imposed P (protocol 'pressure') or the stress unit in which kappa is given ('volume')."""
        return float(self.data["loading"]["P"])

    @property
    def geometry(self) -> str:
        """'lees-edwards' (the default, not written into the scene's record) or 'walls'."""
        return self.data.get("geometry", "lees-edwards")

    @property
    def engine(self) -> str:
        return self.data["engine"]

    @property
    def inertia(self) -> str:
        """2D moment of inertia of the grains: 'disk' or 'sphere' (3D: always 'sphere').
        Lees-Edwards decks use disks in 2D; walls: the scene's walls.inertia, default disk (the only
        choice of LIGGGHTS 3.8 in 2D: its fix nve/sphere uses m r^2/2 there, measured)."""
        if self.dimension == 3:
            return "sphere"
        if self.geometry != "walls":
            return "disk"
        return self.data["walls"].get("inertia") or "disk"

    @property
    def observables(self) -> set[str]:
        return set(self.data["observables"])

    @property
    def insitu(self) -> bool:
        """output.insitu: the contact sums are computed inside the run (absent: false; left out
        of the record when not given, so older run folders keep their scene)."""
        return bool(self.data["output"].get("insitu", False))

    # --- derived ------------------------------------------------------------------------------
    @property
    def width(self) -> float:
        return float(self.data["polydispersity"]["width"])

    @property
    def d_min(self) -> float:
        return 1.0 - self.width

    @property
    def d_max(self) -> float:
        return 1.0 + self.width

    @cached_property
    def contact(self) -> ContactLaw:
        c = self.data["contact"]
        return ContactLaw(self.dimension, float(c["kappa"]), self.pressure, float(c["e"]),
                          float(c["mu_p"]), float(c["kt_over_kn"]), float(c["gammat_over_gamman"]),
                          self.d_min, self.d_max)

    @property
    def t_i(self) -> float:
        """Inertial time d sqrt(rho/P)."""
        return math.sqrt(1.0 / self.pressure)

    @property
    def gamma_dot(self) -> float:
        lo = self.data["loading"]
        return float(lo["gamma_dot"]) if "gamma_dot" in lo else float(lo["I"]) / self.t_i

    @property
    def inertial_number(self) -> float | None:
        """Imposed I (None at fixed volume, where P is an output)."""
        return self.gamma_dot * self.t_i if self.protocol == "pressure" else None

    @property
    def dt(self) -> float:
        """x min(t_c, 2 pi/omega_0, 2 pi/gamma_n) of the smallest pair (contact.ContactLaw.time_step)."""
        return self.contact.time_step(float(self.data["timestep"]["dt_over_tc"]))

    @property
    def mean_grain_volume(self) -> float:
        """Expected grain area/volume for diameters uniform in [d_min, d_max] (exact moments)."""
        a, b, D = self.d_min, self.d_max, self.dimension
        if b == a:
            return grain_volume(a, D)
        # <d^D> for a uniform distribution = (b^(D+1) - a^(D+1)) / ((D+1)(b-a))
        moment = (b ** (D + 1) - a ** (D + 1)) / ((D + 1) * (b - a))
        return grain_volume(1.0, D) * moment

    @property
    def mean_grain_mass(self) -> float:
        return self.mean_grain_volume  # rho = 1

    @property
    def needs_contacts(self) -> bool:
        return bool(self.observables & CONTACT_OBSERVABLES)

    @property
    def needs_grains(self) -> bool:
        return bool(self.observables & GRAIN_OBSERVABLES)

    @property
    def needs_grain_forces(self) -> bool:
        return bool(self.observables & FORCE_OBSERVABLES)

    @property
    def target_error(self) -> dict[str, float]:
        """{observable: relative standard error} of an adaptive run ({} for a fixed length)."""
        return dict(self.data.get("target_error", {}))

    def steps_for_strain(self, strain: float) -> int:
        """Steps needed to shear by ``strain`` at the true rate gamma_dot."""
        return int(round(strain / (self.gamma_dot * self.dt)))

    def interval_steps(self, key: str) -> int:
        """A sampling interval from ``output`` (in strain) as a whole number of steps, at least 1."""
        return max(1, self.steps_for_strain(float(self.data["output"][key])))

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.data, sort_keys=False)

