"""TOML values -> frozen dataclasses, by the dataclasses' type hints.

The generic half of the config layer: :func:`parse` walks a dataclass's fields and
their hints (dataclasses, ``Literal``, tuples, tables, unions, scalars), so adding a
key to the schema (:mod:`pipeline.config`) means adding a field.  Every problem is
added with its key path (:class:`pipeline.problems.Problem`) instead of raised, so a
file's problems come together.

Two kinds of field take keys from tables: a :class:`KeysOf` field takes the rest of
its table as the dataclass another field names (a substructure's model type), and a
:class:`SectionsOf` field holds the optional sections a table lists (the analyses
after coupling).  Both look their tables up whenever a config is parsed, like
:class:`OneOf`.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
from typing import Annotated, Any, Literal

from pipeline.problems import Problem, Problems


@dataclass(frozen=True)
class OneOf:
    """The allowed values of a text key, looked up in their table whenever a config is
    parsed: ``Annotated[str, OneOf(registry.coupling_method_names)]``.  A value added
    to the table (a coupling method in the registry) is then accepted with no second
    list, and the error lists what the table holds now.

    Attributes
    ----------
    values : callable
        ``values() -> tuple of str``.
    """

    values: Callable[[], tuple[str, ...]]


def allowed_values(hint: Any) -> tuple[Any, ...] | None:
    """The values a ``Literal`` or ``Annotated[str, OneOf(...)]`` hint allows (else None)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Literal:
        return args
    if origin is Annotated:
        for extra in hint.__metadata__:
            if isinstance(extra, OneOf):
                return tuple(extra.values())
    return None


def parse(cls: type, data: Any, path: str, problems: Problems) -> Any:
    """Convert ``data`` to ``cls`` (a dataclass or type hint), appending problems."""
    if is_dataclass(cls):
        return _parse_dataclass(cls, data, path, problems)
    if cls is Any:  # checked by whatever consumes it (e.g. a filter's parameters)
        return data
    origin, args = typing.get_origin(cls), typing.get_args(cls)
    allowed = allowed_values(cls)
    if allowed is not None:
        if data not in allowed:
            problems.add(path, f"expected one of {list(allowed)}, got {data!r}")
        return data
    if origin is tuple:
        if not isinstance(data, list):
            problems.add(path, f"expected an array, got {type(data).__name__} {data!r}")
            return ()
        if args[-1] is Ellipsis:
            return tuple(
                parse(args[0], item, f"{path}[{i}]", problems) for i, item in enumerate(data)
            )
        if len(data) != len(args):
            problems.add(path, f"expected {len(args)} items, got {len(data)}: {data!r}")
            return ()
        return tuple(
            parse(a, item, f"{path}[{i}]", problems) for i, (a, item) in enumerate(zip(args, data))
        )
    if origin is dict:
        if not isinstance(data, dict):
            problems.add(path, f"expected a table, got {data!r}")
            return {}
        return {
            key: parse(args[1], value, f"{path}.{key}", problems) for key, value in data.items()
        }
    if origin in (typing.Union, types.UnionType):
        if data is None and type(None) in args:
            return None
        return _parse_union([a for a in args if a is not type(None)], data, path, problems)
    return _parse_scalar(cls, data, path, problems)


def _parse_union(options: list[Any], data: Any, path: str, problems: Problems) -> Any:
    """The first alternative that ``data`` parses as; else the first one's problems."""
    first = Problems()
    for option in options:
        found = Problems()
        value = parse(option, data, path, found)
        if not found:
            return value
        first = first or found
    if len(options) == 1:
        problems += first
    else:
        expected = [_name(o) for o in options]
        problems.add(path, f"expected one of {expected}, got {type(data).__name__} {data!r}")
    return None


def _name(hint: Any) -> str:
    allowed = allowed_values(hint)
    if allowed is not None:
        return " | ".join(map(repr, allowed))
    if typing.get_origin(hint) is dict:
        return "table"
    return getattr(hint, "__name__", str(hint))


def _parse_scalar(cls: type, data: Any, path: str, problems: Problems) -> Any:
    accepted = {float: (int, float), int: (int,), str: (str,), bool: (bool,)}[cls]
    if isinstance(data, bool) and cls is not bool or not isinstance(data, accepted):
        problems.add(path, f"expected {cls.__name__}, got {type(data).__name__} {data!r}")
        return cls()
    return cls(data)


@dataclass(frozen=True)
class KeysOf:
    """A field that takes the rest of its table: the keys that are not the table's own
    fields, parsed as the dataclass ``types()[table[selector]]`` (a substructure's model
    type, :mod:`pipeline.config_models`).  Without the selector the table has no other
    keys and the field is None.

    Attributes
    ----------
    selector : str
        The field whose value names the dataclass (``"model"``).
    types : callable
        ``types() -> {name: dataclass}``, looked up whenever a config is parsed.
    """

    selector: str
    types: Callable[[], Mapping[str, type]]

    def dataclass_of(self, data: Mapping[str, Any]) -> type | None:
        """The dataclass the table's selector names (None: no selector or unknown)."""
        name = data.get(self.selector)
        return self.types().get(name) if isinstance(name, str) else None

    def users(self, key: str) -> list[str]:
        """The selector values whose dataclass has ``key``."""
        return [name for name, cls in self.types().items() if key in {f.name for f in fields(cls)}]


@dataclass(frozen=True)
class Section:
    """One optional section of a :class:`SectionsOf` table.

    Attributes
    ----------
    hint : type hint
        What the section parses as: a dataclass (``[tpa]``) or a tuple of one (an
        array of tables, ``[[joints]]``).
    doc : str
        Its meaning, for the config reference.
    """

    hint: Any
    doc: str


@dataclass(frozen=True)
class SectionsOf:
    """A field that holds the optional sections of its table that ``types()`` names
    (``{key: Section}``, looked up whenever a config is parsed), as ``{key: value}``
    in the table's order, the sections not given left out."""

    types: Callable[[], Mapping[str, Section]]


def sections_of(types: Callable[[], Mapping[str, Section]], text: str) -> Any:
    """A :class:`SectionsOf` field (default: no section) with its documentation."""
    return field(default_factory=dict, metadata={"doc": text, "sections_of": SectionsOf(types)})


def rest_field(fields_of: list[Any]) -> Any:
    """The :class:`KeysOf` field among a dataclass's fields, or None."""
    return next((f for f in fields_of if "keys_of" in f.metadata), None)


def _unknown_key(
    key: str, rest: KeysOf | None, data: Mapping[str, Any], prefix: str, names: set[str]
) -> Problem:
    users = rest.users(key) if rest is not None else []
    if rest is not None and users:
        given = data.get(rest.selector)
        return Problem(
            prefix + key,
            f"applies to {rest.selector} = {' | '.join(map(repr, users))}, "
            f"not to {rest.selector} = {given!r}; remove it",
        )
    return Problem(prefix + key, f"unknown key; allowed keys here: {sorted(names)}")


def _parse_dataclass(cls: type, data: Any, path: str, problems: Problems) -> Any:
    if not isinstance(data, dict):
        problems.add(path or "config", f"expected a table, got {data!r}")
        return None
    hints = typing.get_type_hints(cls, include_extras=True)
    public = [f for f in fields(cls) if not f.metadata.get("internal")]
    rest = rest_field(public)
    own = [f for f in public if f is not rest]
    keys_of = rest.metadata["keys_of"] if rest is not None else None
    others = keys_of.dataclass_of(data) if keys_of is not None else None
    names = {f.name for f in own} | ({f.name for f in fields(others)} if others else set())
    held = next((f for f in own if "sections_of" in f.metadata), None)
    sections = held.metadata["sections_of"].types() if held is not None else {}
    names |= set(sections)
    prefix = f"{path}." if path else ""
    # An unknown type is the selector's problem; its keys are not judged against no type.
    untyped = keys_of is not None and others is None and data.get(keys_of.selector) is not None
    for key in data:
        if key not in names and not (untyped and keys_of is not None and keys_of.users(key)):
            problems.append(_unknown_key(key, keys_of, data, prefix, names))
    found = Problems()  # in the values: the dataclass cannot be made
    values = {}
    for f in own:
        if f is held:
            values[f.name] = {
                key: parse(section.hint, data[key], prefix + key, found)
                for key, section in sections.items()
                if key in data
            }
        elif f.name in data:
            values[f.name] = parse(hints[f.name], data[f.name], prefix + f.name, found)
        elif f.default is MISSING and f.default_factory is MISSING:
            found.add(prefix + f.name, f"missing required key ({f.metadata['doc']})")
    if rest is not None and others is not None:
        keys = {f.name for f in fields(others)}
        mine = {key: value for key, value in data.items() if key in keys}
        values[rest.name] = _parse_dataclass(others, mine, path, found)
    problems += found
    return None if found else cls(**values)


def keys_of(selector: str, types: Callable[[], Mapping[str, type]], text: str) -> Any:
    """A :class:`KeysOf` field (default None) with its documentation."""
    return field(default=None, metadata={"doc": text, "keys_of": KeysOf(selector, types)})


def documented(text: str, default: Any = MISSING) -> Any:
    """A schema field with its documentation (``metadata["doc"]``) and default (a fresh
    copy of a list or dict default for every instance)."""
    if default is MISSING:
        return field(metadata={"doc": text})
    if isinstance(default, list | dict):
        return field(default_factory=lambda: type(default)(default), metadata={"doc": text})
    return field(default=default, metadata={"doc": text})
