"""Typed, validated configuration: one way to declare a field's doc and bounds, one check.

A config is a frozen dataclass deriving from :class:`Config`. Each field is declared with
:func:`field`, which carries its documentation, unit and rules next to the default::

    @dataclass(frozen=True)
    class HoleConfig(Config):
        SECTION: ClassVar[str] = "hole"

        clearance_mm: float = field(0.5, "diametral clearance [mm]", unit="mm", bounds=(0.2, 5.0))
        segments: int = field(32, "boxes forming the bore wall", bounds=(12, 96))

:class:`Config`'s ``__post_init__`` walks the fields and checks every rule (:func:`validate`);
rules that tie fields together go in :meth:`Config.check` and raise through
:meth:`Config.error`, so every message has one style and names the key::

    hole.clearance_mm = 9.0 is outside [0.2, 5.0] mm

Constructed directly, the key is ``<SECTION>.<field>`` (the class name without a ``SECTION``;
the bare field for a top-level config, ``SECTION = ""``); read from TOML or a dict
(:func:`from_dict`) it is the full dotted path of the file (``follow.ibvs.gain_zero``). Unknown
keys and values of the wrong type raise :class:`ConfigError` naming the key too.

Why dataclasses and not a validation library: no runtime dependency is added, the configs stay
frozen dataclasses that the TOML round trip (:func:`to_toml`, :func:`from_dict`) already reads
and writes, and the bounds are plain data (:func:`field_bounds`) a bench can draw populations of
cells from.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar, Self, TypeVar, get_type_hints

from tendtree.skills.errors import ConfigError

C = TypeVar("C")

#: A closed interval [lo, hi]; None leaves that side open.
Bounds = tuple[float | None, float | None]


def field(
    default: Any = dataclasses.MISSING,
    doc: str = "",
    *,
    default_factory: Any = dataclasses.MISSING,
    unit: str = "",
    bounds: Bounds | Sequence[Bounds] | None = None,
    positive: bool = False,
    choices: Sequence[Any] | None = None,
) -> Any:
    """A dataclass field with its documentation (units in brackets) and its rules.

    Args:
        default: the default value (tuples for sequences).
        doc: what the field means, with its unit.
        default_factory: instead of ``default``, e.g. a nested config class.
        unit: the unit printed after a bound in error messages ("mm", "m/s").
        bounds: ``(lo, hi)`` closed interval (None: open side); for a tuple field it bounds
            every element, or give one interval per element.
        positive: the value (every element) must be > 0.
        choices: the allowed values.
    """
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for sequence defaults")
    meta = {
        "doc": doc,
        "unit": unit,
        "bounds": bounds,
        "positive": positive,
        "choices": None if choices is None else tuple(choices),
    }
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def field_as(cls: type, name: str, default: Any) -> Any:
    """Field ``name`` of config ``cls`` (its documentation, unit and rules) with another
    default: a config that derives from ``cls`` and only differs there redeclares it with this
    instead of repeating the declaration."""
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for sequence defaults")
    base = {f.name: f for f in dataclasses.fields(cls)}[name]
    return dataclasses.field(default=default, metadata=base.metadata)


def _fmt(v: Any) -> str:
    return repr(v)


def _interval(lo: float | None, hi: float | None) -> str:
    return f"[{'-inf' if lo is None else _fmt(lo)}, {'inf' if hi is None else _fmt(hi)}]"


def bound_problem(
    value: Any,
    *,
    bounds: Bounds | None = None,
    positive: bool = False,
    integer: bool = False,
    unit: str = "",
) -> str | None:
    """What is wrong with a number under these rules ("= 9.0 is outside [0.2, 5.0] mm"), or
    None when it keeps them."""
    u = f" {unit}" if unit else ""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return f"must be {'an integer' if integer else 'a number'}, got {value!r}"
    if integer and not isinstance(value, numbers.Integral):
        return f"must be an integer, got {value!r}"
    v = float(value)
    if not math.isfinite(v):
        return f"must be finite, got {value!r}"
    if positive and not v > 0:
        return f"= {_fmt(value)} must be > 0{u}"
    if bounds is not None:
        lo, hi = bounds
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            return f"= {_fmt(value)} is outside {_interval(lo, hi)}{u}"
    return None


def check_value(
    key: str,
    value: Any,
    *,
    bounds: Bounds | None = None,
    positive: bool = False,
    integer: bool = False,
    unit: str = "",
) -> None:
    """Raise a ConfigError in the configs' style unless ``value`` keeps the rules (for function
    arguments that are not config fields)."""
    problem = bound_problem(value, bounds=bounds, positive=positive, integer=integer, unit=unit)
    if problem is not None:
        raise config_error(key, problem)


def config_error(key: str, problem: str) -> ConfigError:
    """The ConfigError ``"<key> <problem>"``, which :func:`from_dict` re-keys to a file's path."""
    return ConfigError(f"{key} {problem}", key=key, problem=problem)


_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    """The resolved field types of a dataclass (the annotations are strings), cached."""
    if cls not in _HINTS:
        _HINTS[cls] = get_type_hints(cls)
    return _HINTS[cls]


def _field_problems(obj: Any, f: dataclasses.Field[Any], hint: Any) -> tuple[str, str] | None:
    """(key relative to ``obj``, problem) of the first broken rule of field ``f``, or None."""
    meta = f.metadata
    value = getattr(obj, f.name)
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        return f.name, f"= {value!r} is not one of {', '.join(map(str, choices))}"
    bounds = meta.get("bounds")
    positive = bool(meta.get("positive"))
    if bounds is None and not positive:
        return None
    unit = meta.get("unit", "")
    if isinstance(value, tuple):
        per_element = bounds is not None and bounds and isinstance(bounds[0], (tuple, list))
        for i, v in enumerate(value):
            b = bounds[i] if per_element else bounds  # type: ignore[index]
            problem = bound_problem(v, bounds=b, positive=positive, unit=unit)
            if problem is not None:
                return f"{f.name}[{i}]", problem
        return None
    problem = bound_problem(value, bounds=bounds, positive=positive, integer=hint is int, unit=unit)
    return None if problem is None else (f.name, problem)


def validate(obj: Any) -> None:
    """Check every field rule of the config ``obj`` (see the module docstring).

    Raises:
        ConfigError: the first broken rule, naming the key.
    """
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        found = _field_problems(obj, f, hints.get(f.name))
        if found is not None:
            raise obj.error(*found) if isinstance(obj, Config) else config_error(*found)


class Config:
    """Base of every configuration dataclass: validated on construction, TOML round trip.

    Subclasses are ``@dataclass(frozen=True)`` with :func:`field` fields; they may set
    ``SECTION`` (the TOML section they usually appear under, used to name keys in messages when
    built directly) and override :meth:`check` for rules between fields.
    """

    SECTION: ClassVar[str | None] = None

    def __post_init__(self) -> None:
        validate(self)
        self.check()

    def check(self) -> None:
        """Rules between fields; raise ``self.error(field, problem)``."""

    @classmethod
    def key(cls, name: str) -> str:
        """The message key of field ``name`` (``hole.clearance_mm``)."""
        section = cls.__name__ if cls.SECTION is None else cls.SECTION
        return f"{section}.{name}" if section else name

    def error(self, name: str, problem: str) -> ConfigError:
        """A ConfigError naming field ``name`` (a dotted path below this config for a field of a
        section), re-keyed to the file's path when read by :func:`from_dict`."""
        err = config_error(self.key(name), problem)
        err.field = name
        return err

    # --- conversions --------------------------------------------------------------------
    def replace(self, **changes: Any) -> Self:
        """A validated copy with some fields (or whole sections) changed."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    def to_dict(self) -> dict[str, Any]:
        """Nested dict of the fields (tuples become lists)."""
        return to_dict(self)

    def to_toml(self, docs: bool = True) -> str:
        """TOML text with every field's documentation as a comment."""
        return to_toml(self, docs)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Self:
        """Build from a nested dict (a parsed TOML file); unknown keys raise a ConfigError."""
        return from_dict(cls, data)

    @classmethod
    def load(cls, path: str | Path) -> Self:
        """Read and validate a TOML file."""
        return load_toml(cls, path)


def field_bounds(cls: type) -> dict[str, Bounds | Sequence[Bounds] | None]:
    """Every field's declared interval (None: unbounded), by field name: the documented ranges
    of a config (e.g. to draw a population of cells)."""
    return {f.name: f.metadata.get("bounds") for f in dataclasses.fields(cls)}


# --- TOML and dicts -----------------------------------------------------------------------
def _coerce(key: str, typ: Any, value: Any) -> Any:
    origin = getattr(typ, "__origin__", None)
    if isinstance(typ, type) and dataclasses.is_dataclass(typ):
        if not isinstance(value, dict):
            raise ConfigError(f"[{key}] must be a table, got {value!r}", key=key)
        return from_dict(typ, value, prefix=key + ".")
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key} must be a number, got {value!r}", key=key)
        return float(value)
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key} must be an integer, got {value!r}", key=key)
        return value
    if typ is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key} must be true or false, got {value!r}", key=key)
        return value
    if typ is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key} must be a string, got {value!r}", key=key)
        return value
    if origin is tuple:
        args = typ.__args__
        item = args[0] if len(args) == 2 and args[1] is Ellipsis else None
        if isinstance(item, type) and dataclasses.is_dataclass(item):  # an array of tables
            if not isinstance(value, (list, tuple)):
                raise ConfigError(f"[[{key}]] must be an array of tables, got {value!r}", key=key)
            return tuple(_coerce(f"{key}[{i}]", item, v) for i, v in enumerate(value))
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * (len(value) if isinstance(value, (list, tuple)) else 0)
        if not isinstance(value, (list, tuple)) or len(value) != len(args):
            raise ConfigError(
                f"{key} must be a list of {len(args)} numbers, got {value!r}", key=key
            )
        return tuple(
            _coerce(f"{key}[{i}]", a, v) for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    return value


def from_dict(cls: type[C], data: dict[str, Any], prefix: str = "") -> C:
    """Build dataclass ``cls`` from a nested dict, rejecting unknown keys; errors name the
    dotted path below ``prefix``."""
    hints = _hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for k in data:
        if k not in names:
            raise ConfigError(
                f"unknown key '{prefix}{k}' (known: {', '.join(sorted(names))})", key=prefix + k
            )
    kwargs = {k: _coerce(prefix + k, hints[k], v) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except ConfigError as e:
        name = getattr(e, "field", "")
        if not name:
            raise
        raise config_error(prefix + name, e.problem) from None
    except TypeError as e:  # pragma: no cover - all fields have defaults
        raise ConfigError(f"{prefix.rstrip('.') or cls.__name__}: {e}") from e


def to_dict(obj: Any) -> dict[str, Any]:
    """Nested dict of a config dataclass (tuples become lists)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = to_dict(v)
        elif isinstance(v, tuple):
            out[f.name] = [to_dict(x) if dataclasses.is_dataclass(x) else x for x in v]
        else:
            out[f.name] = v
    return out


def _is_table_array(v: Any) -> bool:
    return isinstance(v, tuple) and bool(v) and all(dataclasses.is_dataclass(x) for x in v)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def to_toml(obj: Any, docs: bool = True) -> str:
    """TOML text of a config dataclass, top-level scalars first, one table per section, with each
    field's documentation (from ``metadata['doc']``) as a comment."""
    lines: list[str] = []
    tables: list[str] = []
    arrays: list[str] = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        doc = f.metadata.get("doc", "")
        if dataclasses.is_dataclass(v):
            tables.append(f.name)
            continue
        if _is_table_array(v):
            arrays.append(f.name)
            continue
        if docs and doc:
            lines.append(f"# {doc}")
        lines.append(f"{f.name} = {_toml_value(v)}")
    sections = [(f"[{name}]", getattr(obj, name)) for name in tables]
    sections += [(f"[[{name}]]", sec) for name in arrays for sec in getattr(obj, name)]
    for header, sec in sections:
        lines.append("")
        lines.append(header)
        for f in dataclasses.fields(sec):
            doc = f.metadata.get("doc", "")
            val = _toml_value(
                list(getattr(sec, f.name))
                if isinstance(getattr(sec, f.name), tuple)
                else getattr(sec, f.name)
            )
            lines.append(f"{f.name} = {val}" + (f"  # {doc}" if docs and doc else ""))
    return "\n".join(lines) + "\n"


#: The largest config file read [bytes] (a cell is a few kB).
MAX_TOML_BYTES = 1 * 2**20


def load_toml(cls: type[C], path: str | Path) -> C:
    """Read a config dataclass from a TOML file, with clear errors for bad files."""
    p = Path(path)
    try:
        if p.stat().st_size > MAX_TOML_BYTES:
            raise ConfigError(f"{p} is larger than a config file ({MAX_TOML_BYTES} bytes)")
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ConfigError(f"cannot read config {p}: {e.strerror}") from e
    except UnicodeDecodeError as e:
        raise ConfigError(f"{p} is not UTF-8 text (byte {e.start}): not a TOML file") from e
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{p} is not valid TOML: {e}") from e
    except RecursionError:
        raise ConfigError(f"{p} is nested too deeply to be a config") from None
    return from_dict(cls, data)
