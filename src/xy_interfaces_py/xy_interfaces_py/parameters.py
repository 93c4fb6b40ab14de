"""Declarative parameters and the ROS 2 params-file format.

Every tunable number of the project is declared once as a :class:`ParamSpec` (name, default,
description, unit, range). The offline simulator and the ROS nodes read the same params file::

    /**:
      ros__parameters:
        experiment:
          controller: M3
        plant:
          x:
            mass_kg: 21.0

Nested mappings under ``ros__parameters`` become dotted names (``plant.x.mass_kg``), exactly as
ROS 2 flattens them. Values are checked against their spec; a bad value raises
:class:`~xy_interfaces_py.errors.ConfigError` naming the parameter, the allowed range and the
value received.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import yaml

from .errors import ConfigError, InputError
from .reading import load_yaml as load_yaml  # (the loader every YAML text goes through)
from .reading import read_text

ParamValue = Union[bool, int, float, str, list[str]]

WILDCARD_NODE = "/**"


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.

    ``minimum``/``maximum`` bound numbers (inclusive unless ``exclusive_minimum``); ``choices``
    restricts strings. Every parameter is read-only in a running node: the nodes build their
    core objects once, at start.
    """

    name: str
    default: ParamValue
    description: str
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] | None = None

    @property
    def kind(self) -> type:
        return type(self.default)

    def expected(self) -> str:
        """A human sentence of what this parameter accepts."""
        kind = self.kind
        if kind is bool:
            return "true or false"
        if kind is str:
            if self.choices:
                return "one of " + ", ".join(self.choices)
            return "a string"
        if kind is list:
            return "a list of strings"
        noun = "an integer" if kind is int else "a finite number"
        parts = []
        if self.minimum is not None:
            parts.append(("> " if self.exclusive_minimum else ">= ") + f"{self.minimum:g}")
        if self.maximum is not None:
            parts.append(f"<= {self.maximum:g}")
        rng = (" " + " and ".join(parts)) if parts else ""
        unit = f" [{self.unit}]" if self.unit else ""
        return f"{noun}{rng}{unit}"

    def check(self, value: object) -> ParamValue:
        """Return ``value`` converted to this parameter's type, or raise ConfigError."""
        kind = self.kind
        given = value

        def bad() -> ConfigError:  # (made only when raised: its sentence costs a parse's time)
            return ConfigError(self.name, self.expected(), given)

        if kind is bool:
            if not isinstance(value, bool):
                raise bad()
            return value
        if kind is str:
            if not isinstance(value, str):
                # YAML reads `case: 1` as an int: accept integers for string choices.
                if isinstance(value, int) and not isinstance(value, bool):
                    value = str(value)
                else:
                    raise bad()
            if self.choices is not None and value not in self.choices:
                raise bad()
            return value
        if kind is list:
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                raise bad()
            return list(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad()
        if kind is int:
            if not isinstance(value, int):
                raise bad()
            number: float = value
        else:
            number = float(value)
        if not math.isfinite(number):
            raise bad()
        if self.minimum is not None:
            if self.exclusive_minimum and not (number > self.minimum):
                raise bad()
            if not (number >= self.minimum):
                raise bad()
        if self.maximum is not None and not (number <= self.maximum):
            raise bad()
        return value if kind is int else float(number)


class ParameterTable:
    """An ordered collection of :class:`ParamSpec` with lookup, validation and defaults."""

    def __init__(self, specs: Iterable[ParamSpec]) -> None:
        self._specs: dict[str, ParamSpec] = {}
        for spec in specs:
            if spec.name in self._specs:
                raise ValueError(f"parameter {spec.name} declared twice")
            spec.check(spec.default)
            self._specs[spec.name] = spec

    def __iter__(self) -> Iterator[ParamSpec]:
        return iter(self._specs.values())

    def __contains__(self, name: object) -> bool:
        return name in self._specs

    def __getitem__(self, name: str) -> ParamSpec:
        return self._specs[name]

    def names(self) -> list[str]:
        return list(self._specs)

    def defaults(self) -> dict[str, ParamValue]:
        return {name: _copy(spec.default) for name, spec in self._specs.items()}

    def resolve(
        self,
        values: Mapping[str, object],
        dynamic_prefixes: Sequence[str] = (),
    ) -> dict[str, object]:
        """Defaults overlaid by ``values``, every value checked.

        Names that start with one of ``dynamic_prefixes`` are passed through unchecked; their
        owner validates them (user-defined disturbance events, for example).
        """
        out: dict[str, object] = dict(self.defaults())
        for name, value in values.items():
            if name in self._specs:
                out[name] = self._specs[name].check(value)
            elif any(name.startswith(p) for p in dynamic_prefixes):
                out[name] = value
            else:
                close = difflib.get_close_matches(name, self._specs.keys(), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise ConfigError(name, "a known parameter" + hint, value)
        return out


def _copy(value: ParamValue) -> ParamValue:
    return list(value) if isinstance(value, list) else value


def flatten(tree: Mapping[str, object], prefix: str = "") -> dict[str, object]:
    """Flatten nested mappings to dotted names, as ROS 2 does for params files."""
    out: dict[str, object] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def unflatten(flat: Mapping[str, object]) -> dict[str, object]:
    """Inverse of :func:`flatten`."""
    tree: dict[str, object] = {}
    for name, value in flat.items():
        node = tree
        *parents, leaf = name.split(".")
        for part in parents:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ValueError(f"parameter {name} lies below the value of {part}")
            node = child
        node[leaf] = value
    return tree


def read_params_file(path: str | Path, node: str = WILDCARD_NODE) -> dict[str, object]:
    """Read a ROS 2 params file and return the flat parameters of section ``node``.

    Raises InputError when the file cannot be read or parsed, ConfigError when its layout is not
    that of a params file.
    """
    path = Path(path)
    text = read_text(path, "params file")
    try:
        doc = load_yaml(text, f"params file {path}")
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise InputError(f"params file {path} is not valid YAML{where}") from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ConfigError(str(path), "a mapping of node names to 'ros__parameters'", type(doc))
    unknown = [key for key in doc if key != node]
    if unknown:
        raise ConfigError(
            str(path), f"only the '{node}' section (one file for every node)", unknown[0]
        )
    section = doc.get(node) or {}
    if not isinstance(section, dict) or set(section) - {"ros__parameters"}:
        raise ConfigError(f"{path}:{node}", "a mapping with the single key 'ros__parameters'",
                          section)
    params = section.get("ros__parameters") or {}
    if not isinstance(params, dict):
        raise ConfigError(f"{path}:{node}.ros__parameters", "a mapping", params)
    return flatten(params)


def dump_params_file(values: Mapping[str, object], table: ParameterTable | None = None) -> str:
    """Render flat parameters as a params-file YAML; with ``table``, add one comment per value:
    its description and what it accepts (type, range, unit)."""
    tree = unflatten(values)
    if table is None:
        return yaml.safe_dump({WILDCARD_NODE: {"ros__parameters": tree}}, sort_keys=False)
    lines = [f"{WILDCARD_NODE}:", "  ros__parameters:"]

    def emit(node: Mapping[str, object], prefix: str, indent: int) -> None:
        for key, value in node.items():
            name = f"{prefix}{key}"
            pad = " " * indent
            if isinstance(value, Mapping):
                lines.append(f"{pad}{key}:")
                emit(value, name + ".", indent + 2)
                continue
            # one line however long (PyYAML folds at 80 columns), without the end-of-document
            # marker a lone scalar gets
            rendered = yaml.safe_dump(value, default_flow_style=True, width=math.inf).strip()
            rendered = rendered.removesuffix("\n...").replace("\n", "\n" + pad + "  ")
            spec = table[name] if name in table else None
            comment = f"  # {spec.description}: {spec.expected()}" if spec is not None else ""
            lines.append(f"{pad}{key}: {rendered}{comment}")

    emit(tree, "", 4)
    return "\n".join(lines) + "\n"
