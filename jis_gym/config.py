"""The configuration surface: nested frozen dataclasses, changed field by field.

Every setting of the project lives in one frozen, validated dataclass —
:class:`~jis_gym.gait.config.GaitConfig`, :class:`~jis_gym.mpc.config.MPCConfig` (with its
:class:`~jis_gym.mpc.config.MPCWeights` and
:class:`~jis_gym.mpc.adaptation.StepAdaptationConfig`),
:class:`~jis_gym.sim.world.WorldConfig`, :class:`~jis_gym.sim.simulator.Push` — nested in
:class:`~jis_gym.evaluation.scenario.ScenarioConfig`. The scenario runner, the environment
and the CLI all change them through :func:`replace_nested` (a mapping of changes, nested
mappings for nested dataclasses, as JSON or a command line gives them), and describe a run
through :func:`changed_fields` (what differs from a reference). The command line's options
are made from the same classes (:func:`add_config_arguments`, :func:`config_changes`), so
nothing maps settings by hand.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import inspect
import re
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

__all__ = [
    "add_config_arguments",
    "attribute_docs",
    "changed_fields",
    "config_changes",
    "dataclass_type",
    "field_types",
    "replace_nested",
]

T = TypeVar("T")


@functools.cache
def field_types(cls: type) -> dict[str, Any]:
    """The resolved type annotation of each field of the dataclass ``cls``."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def dataclass_type(annotation: Any) -> type | None:
    """The dataclass in ``annotation`` (``X``, ``X | None``), or None."""
    if dataclasses.is_dataclass(annotation) and isinstance(annotation, type):
        return annotation
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        for arg in typing.get_args(annotation):
            if dataclasses.is_dataclass(arg) and isinstance(arg, type):
                return arg
    return None


def _coerce(annotation: Any, current: Any, value: Any, path: str) -> Any:
    """``value`` as the field's type: a mapping for a nested dataclass is applied to the
    current value (or to the dataclass's defaults), a list for a tuple becomes a tuple."""
    nested = dataclass_type(annotation)
    if nested is not None and isinstance(value, Mapping):
        base = current if isinstance(current, nested) else nested()
        return replace_nested(base, value, path=path)
    if isinstance(value, list) and (
        isinstance(current, tuple) or typing.get_origin(annotation) is tuple
    ):
        return tuple(value)
    return value


def _check_type(annotation: Any, value: Any, path: str) -> None:
    """``ValueError`` naming ``path`` for a value of the wrong type for a scalar field
    (``bool``, ``int``, ``float`` or ``str``, optional or not); the class checks the range."""
    leaf = _leaf_type(annotation)
    if value is None and type(None) in typing.get_args(annotation):
        return
    expected = {bool: (bool,), int: (int,), float: (int, float), str: (str,)}.get(leaf)
    if expected is None:
        return
    if not isinstance(value, expected) or (isinstance(value, bool) and leaf is not bool):
        raise ValueError(f"{path} must be a {leaf.__name__}, got {value!r}")


def replace_nested(config: T, changes: Mapping[str, Any], *, path: str = "") -> T:
    """A copy of the frozen dataclass ``config`` with ``changes`` applied (validated again).

    ``changes`` maps field names to new values; a nested dataclass field takes a mapping of
    its own changes (``{"weights": {"feasibility": 1.0}}``) or a whole instance, an optional
    one None. Lists become tuples where the field holds a tuple, so JSON round-trips.

    Raises:
        ValueError: for a field ``config`` does not have (the message lists the valid
            ones), or a value its class rejects (the class's own message, prefixed with the
            field's dotted path).
    """
    if not isinstance(changes, Mapping):
        raise ValueError(f"{path or type(config).__name__}: expected a mapping of field "
                         f"changes, got {type(changes).__name__}")  # fmt: skip
    types_ = field_types(type(config))
    unknown = sorted(set(changes) - set(types_))
    if unknown:
        where = path.rstrip(".") or type(config).__name__
        raise ValueError(
            f"{where}: unknown field(s) {', '.join(unknown)}; valid fields: {', '.join(types_)}"
        )
    for name, value in changes.items():
        _check_type(types_[name], value, f"{path}{name}")
    values = {
        name: _coerce(types_[name], getattr(config, name), value, f"{path}{name}.")
        for name, value in changes.items()
    }
    try:
        return dataclasses.replace(config, **values)
    except (TypeError, ValueError) as exc:
        raise ValueError(_prefixed(str(exc), path, type(config).__name__)) from None


def _prefixed(message: str, path: str, class_name: str) -> str:
    """``message`` of a class's own check, prefixed with the dotted ``path`` of its field,
    without the class or field name the message may already start with."""
    last = path.rstrip(".").rsplit(".", 1)[-1]
    for own in (f"{class_name}.", f"{last}." if last else None):
        if own and message.startswith(own):
            message = message[len(own) :]
    return f"{path}{message}"


def changed_fields(config: Any, reference: Any, *, prefix: str = "") -> dict[str, Any]:
    """The leaf fields where the dataclass ``config`` differs from ``reference`` (same type),
    as ``{"dotted.path": value}``; nested dataclasses are compared field by field."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        mine, theirs = getattr(config, f.name), getattr(reference, f.name)
        if mine == theirs:
            continue
        if dataclasses.is_dataclass(mine) and type(mine) is type(theirs):
            out.update(changed_fields(mine, theirs, prefix=f"{prefix}{f.name}."))
        elif dataclasses.is_dataclass(mine) and theirs is None:
            # An optional part switched on: say so, then what differs from its defaults.
            out[f"{prefix}{f.name}"] = "on"
            out.update(changed_fields(mine, type(mine)(), prefix=f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = mine
    return out


# ----------------------------------------------------------------------------- command line
def attribute_docs(cls: type) -> dict[str, str]:
    """The first sentence of each entry of the ``Attributes:`` section of ``cls``'s
    docstring (an entry naming several fields, ``a, b: ...``, documents each)."""
    doc = inspect.getdoc(cls) or ""
    docs: dict[str, str] = {}
    names: list[str] = []
    inside = False
    for line in doc.splitlines():
        if line.strip() == "Attributes:":
            inside = True
            continue
        if not inside:
            continue
        if line and not line.startswith(" "):
            break
        entry = re.match(r"^    ([A-Za-z_][\w, ]*):\s*(.*)$", line)
        if entry:
            names = [n.strip() for n in entry.group(1).split(",")]
            for n in names:
                docs[n] = entry.group(2)
        elif names and line.startswith("        "):
            for n in names:
                docs[n] += " " + line.strip()
    return {n: _first_sentence(text) for n, text in docs.items()}


def _first_sentence(text: str) -> str:
    match = re.match(r"^(.*?[.;])(\s|$)", text)
    return (match.group(1) if match else text).rstrip(".;")


def _leaf_type(annotation: Any) -> Any:
    """``annotation`` without ``| None``."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        return args[0] if len(args) == 1 else annotation
    return annotation


def add_config_arguments(
    parser: argparse.ArgumentParser,
    cls: type,
    prefix: str,
    *,
    aliases: Mapping[str, str] | None = None,
    title: str | None = None,
) -> None:
    """One option per field of the dataclass ``cls``, nested dataclasses recursively:
    ``--{prefix}.{field-name}`` (``--mpc.contact-sampling sample``), its choices from a
    ``Literal``, its help from the class docstring; booleans get ``--no-…`` too.

    Given options land in the namespace under their dotted path (``"mpc.contact_sampling"``),
    others not at all: :func:`config_changes` collects them. ``aliases`` adds a short name
    to a path (``{"gait.velocity_mps": "--speed"}``); the default of each field is the
    reference's it changes, shown as none here.
    """
    aliases = aliases or {}
    group = parser.add_argument_group(title or f"{cls.__name__} ({prefix}.*)")
    docs = attribute_docs(cls)
    for name, annotation in field_types(cls).items():
        path = f"{prefix}.{name}"
        nested = dataclass_type(annotation)
        if nested is not None:
            add_config_arguments(parser, nested, path, aliases=aliases,
                                 title=f"{nested.__name__} ({path}.*)")  # fmt: skip
            continue
        flags = [f"--{path.replace('_', '-')}"]
        if path in aliases:
            flags.append(aliases[path])
        kwargs: dict[str, Any] = {
            "dest": path, "default": argparse.SUPPRESS, "metavar": name.upper(),
            "help": docs.get(name, "").replace("%", "%%"),
        }  # fmt: skip
        leaf = _leaf_type(annotation)
        origin = typing.get_origin(leaf)
        if leaf is bool:
            kwargs["action"] = argparse.BooleanOptionalAction
            del kwargs["metavar"]
        elif origin is typing.Literal:
            kwargs["choices"] = typing.get_args(leaf)
            kwargs["metavar"] = "{" + ",".join(kwargs["choices"]) + "}"
        elif origin is tuple:
            args = typing.get_args(leaf)
            kwargs["type"] = args[0]
            kwargs["nargs"] = "+" if len(args) == 2 and args[1] is Ellipsis else len(args)
        elif leaf in (int, float, str):
            kwargs["type"] = leaf
        else:  # nothing else can be given on a command line
            continue
        group.add_argument(*flags, **kwargs)


def config_changes(args: argparse.Namespace, prefix: str) -> dict[str, Any]:
    """The options :func:`add_config_arguments` added under ``prefix`` that were given, as a
    nested mapping of changes for :func:`replace_nested` (tuples for multi-value options)."""
    changes: dict[str, Any] = {}
    for dest, value in vars(args).items():
        if not dest.startswith(prefix + "."):
            continue
        *parents, leaf = dest[len(prefix) + 1 :].split(".")
        node = changes
        for parent in parents:
            node = node.setdefault(parent, {})
        node[leaf] = tuple(value) if isinstance(value, list) else value
    return changes
