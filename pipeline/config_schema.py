"""The study config's schema as data: every key path with its type, default and meaning.

The schema is the frozen dataclasses of :mod:`pipeline.config` (:class:`StudyConfig` and
its sections), each field documented by :func:`pipeline.config_parse.documented`.
:func:`walk` yields one :class:`Key` per key a study file may hold, in file order:
tables (``[noise]``), arrays of tables (``[[substructures]]``, written
``substructures[]`` in a path) and the keys inside them. The documentation's config
reference is rendered from it (``docs/_ext/config_reference.py``), and the tests check
that every key has a meaning and that every key the documentation writes is one of
these (:func:`unknown_keys`).

A few tables are open in the schema (``dict[str, Any]``) because another part of the
code parses them later as one of the schema's sections, with the same key checks:
:data:`PARSED_LATER`. The other open tables (a reader's ``read`` options, a filter's
``parameters``, DoF label mappings, ...) hold names that are not config keys.
"""

from __future__ import annotations

import dataclasses
import functools
import operator
import types
import typing
from collections.abc import Iterator, Mapping
from dataclasses import MISSING, dataclass, fields, is_dataclass
from typing import Any, Literal

from pipeline.config import (
    FileSource,
    JointSection,
    SemmModelOptions,
    StudyConfig,
    Substructure,
    TpaSection,
)
from pipeline.config_parse import allowed_values

#: Open tables (owner section, key) whose keys another module parses as this section:
#: a SEMM entry's ``numerical`` model and ``experimental`` source
#: (:mod:`pipeline.semm.substructure`), the measured assemblies of ``[tpa]`` and
#: ``[[joints]]`` (:mod:`pipeline.tpa.study`).
PARSED_LATER: dict[tuple[type, str], type] = {
    (SemmModelOptions, "numerical"): Substructure,
    (SemmModelOptions, "experimental"): FileSource,
    (TpaSection, "assembly"): FileSource,
    (JointSection, "assembly"): FileSource,
}

#: Key kinds: a value, a table (section), an array of tables, an open table.
KeyKind = Literal["value", "table", "array of tables", "open table"]


@dataclass(frozen=True)
class Key:
    """One key of the study config.

    Attributes
    ----------
    path : str
        Dotted key path from the file's top, arrays of tables marked ``[]``
        (``substructures[].vpt.outlier_limit``).
    type : str
        What the value is, in TOML terms (``float``, ``array of string``,
        ``"H1" | "H2" | "Hv"``).
    default : str
        The default as a TOML literal; ``""`` when the key is required, ``"(not set)"``
        when it is optional without a value.
    required : bool
        The key must be given (when its table is).
    meaning : str
        Its documentation (``documented(...)``); empty when the field has none.
    kind : str
        ``"value"``, ``"table"``, ``"array of tables"`` or ``"open table"``.
    keys_of : str or None
        For an open table of :data:`PARSED_LATER`: the name of the section whose keys
        it takes.
    """

    path: str
    type: str
    default: str
    required: bool
    meaning: str
    kind: KeyKind
    keys_of: str | None = None

    @property
    def section(self) -> str:
        """The path of the table that holds the key (``""`` for the top level)."""
        return self.path.rpartition(".")[0]

    @property
    def name(self) -> str:
        """The key itself, the path's last part."""
        return self.path.rpartition(".")[2].removesuffix("[]")


def _public(cls: type) -> list[Any]:
    return [f for f in fields(cls) if not f.metadata.get("internal")]


@dataclass(frozen=True)
class _Field:
    """A key of a section: its name, hint, default (TOML text, required), meaning, the
    class that declares it, and the model types that take it (empty: every entry)."""

    name: str
    hint: Any
    default: tuple[str, bool]
    doc: str
    owner: type
    users: tuple[str, ...] = ()

    @classmethod
    def of(cls, f: Any, owner: type, users: tuple[str, ...] = ()) -> _Field:
        """The key of a dataclass field."""
        hint = typing.get_type_hints(owner, include_extras=True)[f.name]
        doc = str(f.metadata.get("doc", "")).strip()
        return cls(f.name, hint, _default(f), doc, owner, users)


def _keys(cls: type) -> list[_Field]:
    """The keys a section's table may hold: its own fields; for a field that takes the
    rest of the table (a substructure's model-type keys) every type's fields, once each
    with the types that take it; for a field of optional sections (the analyses), each
    section."""
    found: list[_Field] = []
    for f in _public(cls):
        if "sections_of" in f.metadata:
            sections = f.metadata["sections_of"].types().items()
            found += [_Field(k, s.hint, ("(not set)", False), s.doc, cls) for k, s in sections]
            continue
        keys_of = f.metadata.get("keys_of")
        if keys_of is None:
            found.append(_Field.of(f, cls))
            continue
        by_name: dict[str, _Field] = {}
        for name, options in keys_of.types().items():
            for inner in _public(options):
                known = by_name.get(inner.name)
                by_name[inner.name] = (
                    dataclasses.replace(known, users=(*known.users, name))
                    if known
                    else _Field.of(inner, options, (name,))
                )
        found += by_name.values()
    return found


def _without_none(hint: Any) -> tuple[Any, bool]:
    """``hint`` without ``None`` and whether ``None`` was allowed."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) < len(typing.get_args(hint)):
            return functools.reduce(operator.or_, args), True
    return hint, False


def _table_class(hint: Any) -> tuple[type | None, bool]:
    """The section class of a table (``False``) or array of tables (``True``) hint."""
    hint, _ = _without_none(hint)
    if is_dataclass(hint):
        return typing.cast(type, hint), False
    args = typing.get_args(hint)
    if (
        typing.get_origin(hint) is tuple
        and len(args) == 2
        and args[1] is Ellipsis
        and is_dataclass(args[0])
    ):
        return typing.cast(type, args[0]), True
    return None, False


_SCALARS = {str: "string", float: "float", int: "integer", bool: "boolean"}


def type_text(hint: Any) -> str:
    """A type hint of the schema in TOML terms (an optional key's ``None`` left out: its
    default says ``(not set)``)."""
    return _type_text(_without_none(hint)[0])


def _type_text(hint: Any) -> str:
    if hint in _SCALARS:
        return _SCALARS[hint]
    if hint is Any:
        return "any"
    if is_dataclass(hint):
        return "table"
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    allowed = allowed_values(hint)
    if allowed is not None:
        return " | ".join(toml_literal(a) for a in allowed)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            inner = args[0]
            return "array of tables" if is_dataclass(inner) else f"array of {_type_text(inner)}"
        return "[" + ", ".join(_type_text(a) for a in args) + "]"
    if origin is dict:
        return "table" if args[1] is Any else f"table of {_type_text(args[1])}"
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        values = [allowed_values(a) for a in options]
        if all(v is not None for v in values):  # one list of values
            return " | ".join(toml_literal(v) for found in values for v in found or ())
        return " or ".join(_type_text(a) for a in options)
    return getattr(hint, "__name__", str(hint))


def toml_literal(value: Any) -> str:
    """A default value written as TOML (a section's default instance: its own defaults)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, tuple | list):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_literal(v)}" for k, v in value.items()) + "}"
    if is_dataclass(value):
        return "(its keys' defaults)"
    return repr(value)


def _default(f: Any) -> tuple[str, bool]:
    """(the default as TOML, required)."""
    if f.default is not MISSING:
        return ("(not set)" if f.default is None else toml_literal(f.default)), False
    if f.default_factory is not MISSING:
        return toml_literal(f.default_factory()), False
    return "", True


def walk(root: type = StudyConfig, prefix: str = "") -> Iterator[Key]:
    """Every key of ``root``'s schema, depth first in field order.

    Parameters
    ----------
    root : dataclass type
        The section to start from (default: the whole file, :class:`StudyConfig`).
    prefix : str
        Path of ``root`` itself (``""`` for the top level).

    Yields
    ------
    Key
        A table's key comes before the keys inside it.
    """
    for key in _keys(root):
        hint = key.hint
        path = f"{prefix}.{key.name}" if prefix else key.name
        section, array = _table_class(hint)
        default, required = key.default
        later = PARSED_LATER.get((key.owner, key.name))
        if section is not None:
            kind: KeyKind = "array of tables" if array else "table"
        else:
            kind = "open table" if _is_open(hint) else "value"
        meaning = key.doc
        yield Key(
            path + ("[]" if array else ""),
            type_text(hint),
            default,
            required,
            f"{', '.join(key.users)}: {meaning}" if key.users and meaning else meaning,
            kind,
            later.__name__ if later else None,
        )
        if section is not None:
            yield from walk(section, path + ("[]" if array else ""))


def _is_open(hint: Any) -> bool:
    hint, _ = _without_none(hint)
    options = (
        typing.get_args(hint)
        if typing.get_origin(hint) in (typing.Union, types.UnionType)
        else (hint,)
    )
    return any(typing.get_origin(o) is dict and typing.get_args(o)[1] is Any for o in options)


def undocumented(root: type = StudyConfig) -> list[str]:
    """The key paths of ``root``'s schema without a meaning."""
    return [key.path for key in walk(root) if not key.meaning]


def section_class(path: str, root: type = StudyConfig) -> type:
    """The section class at a table path (``"substructures[].vpt"``; ``""``: ``root``).

    Raises
    ------
    KeyError
        When the path names no table of the schema.
    """
    cls = root
    for part in filter(None, path.split(".")):
        name = part.removesuffix("[]")
        key = next((k for k in _keys(cls) if k.name == name), None)
        if key is None:
            raise KeyError(f"{path}: {name!r} is not a key of {cls.__name__}")
        found, _ = _table_class(key.hint)
        later = PARSED_LATER.get((key.owner, name))
        if found is None and later is None:
            raise KeyError(f"{path}: {name!r} is not a table of {cls.__name__}")
        cls = typing.cast(type, found or later)
    return cls


def unknown_keys(
    document: Mapping[str, Any], root: type = StudyConfig, prefix: str = ""
) -> list[str]:
    """The key paths of a (partial) parsed TOML document that ``root``'s schema lacks.

    Tables and arrays of tables are followed into their sections, and the open tables
    of :data:`PARSED_LATER` into the section that parses them; other open tables (their
    keys are names, not config keys) are not. Values are not checked (the config
    loader does that).
    """
    known = {k.name: k for k in _keys(root)}
    found = []
    for key, value in document.items():
        path = f"{prefix}.{key}" if prefix else key
        if key not in known:
            found.append(path)
            continue
        section, array = _table_class(known[key].hint)
        section = section or PARSED_LATER.get((known[key].owner, key))
        if section is None:
            continue
        items = value if isinstance(value, list) else [value]
        for i, item in enumerate(items):
            if isinstance(item, Mapping):
                found += unknown_keys(item, section, f"{path}[{i}]" if array else path)
    return found
