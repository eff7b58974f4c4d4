"""Generic loader for nested frozen dataclasses from TOML files plus dotted overrides."""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import math
import tomllib
import types
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Literal

from mjx_walk.errors import UserError

__all__ = [
    "ConfigError",
    "load_config",
    "from_dict",
    "to_dict",
    "apply_overrides",
    "parse_value",
    "replace_path",
    "get_path",
    "field_names",
]

# Top-level TOML key naming a parent file; reserved (a schema may not use it at top level).
EXTENDS_KEY = "extends"


class ConfigError(UserError, ValueError):
    """Invalid configuration; carries .key (dotted name, or None) and a human message."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key
        self.message = message

    def __str__(self) -> str:
        return self.message

    def __reduce__(self):
        # Keep .key when pickled (e.g. sent back from a worker process).
        return (type(self), (self.message, self.key))


# --------------------------------------------------------------------------- type helpers


@functools.lru_cache(maxsize=None)
def _fields(cls: type) -> dict[str, Any]:
    """Map each init field name of dataclass `cls` to its resolved type, in declaration order."""
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"expected a dataclass type, got {cls!r}")
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.init}


def _unwrap_optional(typ: Any) -> tuple[Any, bool]:
    """Return (inner type, is_optional) for `X | None`; other unions are unsupported."""
    if typing.get_origin(typ) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(typ) if a is not type(None)]
        if len(args) != 1:
            raise TypeError(f"unsupported union type {typ!r} (only 'X | None' is allowed)")
        return args[0], len(args) < len(typing.get_args(typ))
    return typ, False


def _is_dataclass_type(typ: Any) -> bool:
    return isinstance(typ, type) and dataclasses.is_dataclass(typ)


def _type_name(typ: Any) -> str:
    """Readable name of a field type for error messages."""
    inner, optional = _unwrap_optional(typ)
    if optional:
        return f"{_type_name(inner)} or None"
    if _is_dataclass_type(inner):
        return f"table ({inner.__name__})"
    if typing.get_origin(inner) is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(inner))
    if typing.get_origin(inner) is tuple:
        args = typing.get_args(inner)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"array of {_type_name(args[0])}"
        return "array (" + ", ".join(_type_name(a) for a in args) + ")"
    return getattr(inner, "__name__", repr(inner))


def _describe(value: Any) -> str:
    """Describe a received value, e.g. "str 'abc'"."""
    if isinstance(value, Mapping):
        return "table"
    if isinstance(value, (list, tuple)):
        return f"array {list(value)!r}"
    return f"{type(value).__name__} {value!r}"


def _type_error(where: str, typ: Any, value: Any, key: str) -> ConfigError:
    return ConfigError(f"{where}: expected {_type_name(typ)}, got {_describe(value)}", key)


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


# --------------------------------------------------------------------------- suggestions


def _all_names(cls: type, prefix: str = "") -> list[str]:
    """Every dotted name (tables and leaves) under `cls`."""
    names = []
    for name, typ in _fields(cls).items():
        full = _join(prefix, name)
        names.append(full)
        inner, _ = _unwrap_optional(typ)
        if _is_dataclass_type(inner):
            names.extend(_all_names(inner, full))
    return names


# Keys that were replaced by a setting of another meaning: the error says what replaces them
# rather than the nearest spelling.
RETIRED = {
    "controller.push_end_frac": "controller.push_sweep (the push now ends when TAR has risen by "
                                "this many rad since it began, not by a share of its start value)",
    "controller.start_push_end_frac": "controller.start_push_tar (the standing start's first push "
                                      "ends when TAR over the leading heel reaches this, rad)",
}


def _unknown_key(full: str, siblings: Iterable[str], prefix: str, root: tuple[type, str]) -> ConfigError:
    """Build an 'unknown key' error with the closest sibling or dotted-name suggestion."""
    if full in RETIRED:
        return ConfigError(f"{full!r} was retired; use {RETIRED[full]}", full)
    siblings = list(siblings)
    last = full.rsplit(".", 1)[-1]
    names = _all_names(*root)
    by_leaf: dict[str, str] = {}
    for n in names:
        by_leaf.setdefault(n.rsplit(".", 1)[-1], n)
    close = functools.partial(difflib.get_close_matches, n=1)
    # Preference: same name in another table, close sibling, close dotted name, close leaf elsewhere;
    # with no siblings (a misspelled table inside a longer path) the close dotted name comes first.
    if not siblings:
        hint = close(full, names) or ([by_leaf[last]] if last in by_leaf else [])
    elif last in by_leaf:
        hint = [by_leaf[last]]
    else:
        hint = [_join(prefix, m) for m in close(last, siblings)]
        hint = hint or close(full, names) or [by_leaf[m] for m in close(last, list(by_leaf))]
    msg = f"unknown key {full!r}"
    if hint:
        msg += f" (did you mean {hint[0]!r}?)"
    return ConfigError(msg, full)


def _unknown_path(dotted: str, i: int, fields: Iterable[str], root_cls: type) -> ConfigError:
    """Unknown segment `i` of a dotted path: name the whole path when a table was misspelled."""
    parts = dotted.split(".")
    if i < len(parts) - 1:
        return _unknown_key(dotted, (), "", (root_cls, ""))
    return _unknown_key(dotted, fields, ".".join(parts[:i]), (root_cls, ""))


# --------------------------------------------------------------------------- coercion / building


def _coerce(
    value: Any, typ: Any, key: str, root: tuple[type, str] | None = None, where: str | None = None
) -> Any:
    """Check `value` against `typ` and convert it (int->float, list->tuple, dict->dataclass)."""
    where = where or key
    inner, optional = _unwrap_optional(typ)
    if value is None:
        if optional:
            return None
        raise _type_error(where, typ, value, key)
    typ = inner
    origin = typing.get_origin(typ)
    if _is_dataclass_type(typ):
        if isinstance(value, typ):
            return value
        if isinstance(value, Mapping):
            return _build(typ, value, key, root or (typ, key))
        raise _type_error(where, typ, value, key)
    if origin is Literal:
        allowed = typing.get_args(typ)
        # Compare type as well so that True does not match 1.
        if any(type(value) is type(a) and value == a for a in allowed):
            return value
        raise ConfigError(
            f"{where}: {value!r} is not allowed; expected one of "
            + ", ".join(repr(a) for a in allowed),
            key,
        )
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise _type_error(where, typ, value, key)
        args = typing.get_args(typ)
        if len(args) == 2 and args[1] is Ellipsis:
            item_types = [args[0]] * len(value)
        else:
            if len(args) != len(value):
                raise ConfigError(
                    f"{where}: expected {len(args)} items, got {len(value)} ({list(value)!r})", key
                )
            item_types = list(args)
        return tuple(
            _coerce(v, t, key, root, f"{where}[{i}]")
            for i, (v, t) in enumerate(zip(value, item_types))
        )
    if typ is bool:
        if isinstance(value, bool):
            return value
        raise _type_error(where, typ, value, key)
    if typ is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise _type_error(where, typ, value, key)
    if typ is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return _finite(float(value), where, key)
        raise _type_error(where, typ, value, key)
    if typ is str:
        if isinstance(value, str):
            return value
        raise _type_error(where, typ, value, key)
    raise TypeError(f"{key}: unsupported field type {typ!r}")


# The walkers' data is float32 on the device: a larger magnitude would become inf there.
FLOAT_MAX = 3.4e38


def _finite(value: float, where: str, key: str) -> float:
    """``value`` if it is a finite number that float32 can hold; every float field is checked."""
    if not math.isfinite(value):
        raise ConfigError(f"{where}: expected a finite number, got {value!r}", key)
    if abs(value) > FLOAT_MAX:
        raise ConfigError(f"{where}: {value!r} is beyond float32's range (|x| <= {FLOAT_MAX:g})", key)
    return value


def _build(cls: type, data: Any, prefix: str, root: tuple[type, str]) -> Any:
    """Construct `cls` from a mapping without running validate()."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{prefix or 'config'}: expected table, got {_describe(data)}", prefix or None)
    fields = _fields(cls)
    kwargs = {}
    for name, value in data.items():
        full = _join(prefix, str(name))
        if name not in fields:
            raise _unknown_key(full, fields, prefix, root)
        kwargs[name] = _coerce(value, fields[name], full, root)
    try:
        return cls(**kwargs)
    except TypeError as e:  # e.g. a field without a default was not given
        raise ConfigError(f"{prefix or cls.__name__}: {e}", prefix or None) from e
    except ValueError as e:  # raised by __post_init__
        if isinstance(e, ConfigError):
            raise
        raise ConfigError(f"{prefix}: {e}" if prefix else str(e), prefix or None) from e


def _run_validate(obj: Any, prefix: str) -> None:
    """Call obj.validate() if present, wrapping ValueError into ConfigError keyed by prefix."""
    validate = getattr(obj, "validate", None)
    if not callable(validate):
        return
    try:
        validate()
    except ConfigError:
        raise
    except ValueError as e:
        raise ConfigError(f"{prefix}: {e}" if prefix else str(e), prefix or None) from e


def _validate_tree(obj: Any, prefix: str) -> None:
    """Validate nested dataclasses innermost first, then `obj` itself."""
    for name in _fields(type(obj)):
        child = getattr(obj, name)
        if dataclasses.is_dataclass(child) and not isinstance(child, type):
            _validate_tree(child, _join(prefix, name))
    _run_validate(obj, prefix)


# --------------------------------------------------------------------------- public API


def from_dict(cls: type, data: Mapping, prefix: str = "") -> Any:
    """Strictly build and validate an instance of dataclass `cls` from a nested mapping."""
    obj = _build(cls, data, prefix, (cls, prefix))
    _validate_tree(obj, prefix)
    return obj


def to_dict(obj: Any) -> dict:
    """Convert a dataclass instance to a nested plain dict (tuples become lists)."""

    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            return {name: plain(getattr(v, name)) for name in _fields(type(v))}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return v

    if not (dataclasses.is_dataclass(obj) and not isinstance(obj, type)):
        raise TypeError(f"expected a dataclass instance, got {obj!r}")
    return plain(obj)


def field_names(cls: type, prefix: str = "") -> list[str]:
    """Every dotted leaf field name of dataclass `cls`, in declaration order."""
    names = []
    for name, typ in _fields(cls).items():
        full = _join(prefix, name)
        inner, _ = _unwrap_optional(typ)
        if _is_dataclass_type(inner):
            names.extend(field_names(inner, full))
        else:
            names.append(full)
    return names


def _resolve_leaf(cls: type, dotted: str) -> Any:
    """Return the type of leaf field `dotted` in `cls`; refuses unknown keys and whole tables."""
    if not dotted or any(not p for p in dotted.split(".")):
        raise ConfigError(f"invalid key {dotted!r}", dotted or None)
    parts = dotted.split(".")
    current: Any = cls
    for i, part in enumerate(parts):
        prefix = ".".join(parts[:i])
        if not _is_dataclass_type(current):
            raise ConfigError(f"{prefix!r} is not a table, cannot set {dotted!r}", dotted)
        fields = _fields(current)
        if part not in fields:
            raise _unknown_path(dotted, i, fields, cls)
        current = fields[part]
        if i < len(parts) - 1:
            current = _unwrap_optional(current)[0]
    table = _unwrap_optional(current)[0]
    if _is_dataclass_type(table):
        example = (field_names(table, dotted) or [dotted + ".<field>"])[0]
        raise ConfigError(f"{dotted!r} is a table; override a leaf such as {example!r}", dotted)
    return current


def parse_value(text: str, typ: Any, key: str) -> Any:
    """Parse override text for a field of type `typ` (TOML syntax; bare strings allowed)."""
    text = text.strip()
    inner, optional = _unwrap_optional(typ)
    if optional and text.lower() in ("none", "null"):
        return None
    is_str = inner is str or (
        typing.get_origin(inner) is Literal
        and all(isinstance(a, str) for a in typing.get_args(inner))
    )
    if is_str and not (len(text) >= 2 and text[0] == text[-1] and text[0] in "'\""):
        value: Any = text  # bare string
    elif inner is bool and text.lower() in ("true", "false"):
        value = text.lower() == "true"
    else:
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text  # not a TOML literal: report it as a string of the wrong type
    return _coerce(value, typ, key)


def apply_overrides(data: Mapping, overrides: Iterable[str], cls: type) -> dict:
    """Return a copy of `data` with "a.b=value" overrides applied (validated against `cls`)."""
    if isinstance(overrides, str):
        overrides = [overrides]
    values = {}
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like 'key=value'", item.strip() or None)
        dotted, text = item.split("=", 1)
        dotted = dotted.strip()
        if not dotted:
            raise ConfigError(f"override {item!r} has an empty key", None)
        values[dotted] = parse_value(text, _resolve_leaf(cls, dotted), dotted)
    return set_values(data, values, cls)


def set_values(data: Mapping, values: Mapping[str, Any], cls: type) -> dict:
    """Return a copy of `data` with typed values set by dotted name (each checked against `cls`:
    the key exists, the value has the field's type)."""
    result = copy.deepcopy(dict(data))
    for dotted, value in values.items():
        value = _coerce(value, _resolve_leaf(cls, dotted), dotted)
        parts = dotted.split(".")
        node = result
        for i, part in enumerate(parts[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            elif not isinstance(child, dict):
                if not isinstance(child, Mapping):
                    full = ".".join(parts[: i + 1])
                    raise ConfigError(f"{full}: expected table, got {_describe(child)}", full)
                child = node[part] = dict(child)
            node = child
        node[parts[-1]] = value
    return result


def get_path(obj: Any, dotted: str) -> Any:
    """Return the value at dotted path `dotted` inside a dataclass instance."""
    parts = dotted.split(".")
    current = obj
    for i, part in enumerate(parts):
        prefix = ".".join(parts[:i])
        if not (dataclasses.is_dataclass(current) and not isinstance(current, type)):
            raise ConfigError(f"{prefix!r} is not a table, cannot get {dotted!r}", dotted)
        fields = _fields(type(current))
        if part not in fields:
            raise _unknown_path(dotted, i, fields, type(obj))
        current = getattr(current, part)
    return current


def replace_path(obj: Any, dotted: str, value: Any) -> Any:
    """Return a copy of `obj` with the field at `dotted` replaced (type-checked, re-validated)."""
    parts = dotted.split(".")
    root = (type(obj), "")
    # Collect the chain of dataclass instances from the root down to the leaf's parent.
    chain = [obj]
    for i, part in enumerate(parts[:-1]):
        chain.append(get_path(obj, ".".join(parts[: i + 1])))
    parent = chain[-1]
    if not (dataclasses.is_dataclass(parent) and not isinstance(parent, type)):
        raise ConfigError(f"{'.'.join(parts[:-1])!r} is not a table, cannot set {dotted!r}", dotted)
    fields = _fields(type(parent))
    if parts[-1] not in fields:
        get_path(obj, dotted)  # raises the unknown-key error with a suggestion
    new = _coerce(value, fields[parts[-1]], dotted, root)
    if dataclasses.is_dataclass(new) and not isinstance(new, type):
        _validate_tree(new, dotted)
    # Rebuild from the leaf up, validating each modified level (innermost first).
    for depth in range(len(parts) - 1, -1, -1):
        node = chain[depth]
        prefix = ".".join(parts[:depth])
        try:
            new = dataclasses.replace(node, **{parts[depth]: new})
        except ValueError as e:  # __post_init__ refused the value
            if isinstance(e, ConfigError):
                raise
            raise ConfigError(f"{prefix}: {e}" if prefix else str(e), prefix or None) from e
        _run_validate(new, prefix)
    return new


def _deep_merge(base: dict, top: Mapping) -> dict:
    """Merge `top` into a copy of `base`: tables merge recursively, other values replace."""
    out = dict(base)
    for k, v in top.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _deep_merge(dict(out[k]), v)
        else:
            out[k] = v
    return out


def _load_toml(path: Path, stack: tuple[Path, ...] = ()) -> dict:
    """Read a TOML file, resolving its `extends` chain (parent values first)."""
    path = path.resolve()
    if path in stack:
        chain = " -> ".join(str(p) for p in (*stack, path))
        raise ConfigError(f"'extends' cycle: {chain}", EXTENDS_KEY)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError as e:
        where = f" (extended by {stack[-1]})" if stack else ""
        raise ConfigError(f"config file not found: {path}{where}") from e
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, expected a TOML config file") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot read the config file: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text (byte {e.start}); a TOML config is UTF-8 "
                          "(binary file, or saved as UTF-16?)") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: invalid TOML: {e}") from e
    parent = data.pop(EXTENDS_KEY, None)
    if parent is None:
        return data
    if not isinstance(parent, str):
        raise ConfigError(f"{path}: {EXTENDS_KEY}: expected str, got {_describe(parent)}", EXTENDS_KEY)
    base = _load_toml(path.parent / parent, (*stack, path))
    return _deep_merge(base, data)


def load_config(
    cls: type,
    path: str | Path | None = None,
    overrides: Iterable[str] = (),
    base_dir: str | Path | None = None,
    values: Mapping[str, Any] | None = None,
) -> Any:
    """Load `cls` from TOML `path` (relative to base_dir if given) plus typed ``values`` by dotted
    name, then "a.b=value" text overrides."""
    data: dict = {}
    if path is not None:
        p = Path(path)
        if base_dir is not None and not p.is_absolute():
            p = Path(base_dir) / p
        data = _load_toml(p)
    if values:
        data = set_values(data, values, cls)
    data = apply_overrides(data, overrides, cls)
    return from_dict(cls, data)
