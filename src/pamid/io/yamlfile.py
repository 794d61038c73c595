"""Reading a YAML config file, bounded: what a small file can make pamid allocate is limited
(size, depth, values with aliases expanded, duplicate keys), and every problem is one
:class:`~pamid.errors.ConfigError`. This module imports only yaml, so that a hostile file
is refused before the simulator and the table libraries are loaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from pamid.errors import ConfigError, shown
from pamid.io.files import special_kind as _special_kind

__all__ = ["BoundedLoader", "read_yaml", "MAX_CONFIG_BYTES", "MAX_CONFIG_VALUES", "MAX_CONFIG_DEPTH"]

#: the largest config file read (bytes)
MAX_CONFIG_BYTES = 10_000_000
#: the most values (scalars, lists and mappings) a config may hold, its aliases expanded
MAX_CONFIG_VALUES = 1_000_000
#: the deepest a config's lists and mappings may nest
MAX_CONFIG_DEPTH = 100


class _Refused(yaml.YAMLError):
    """A YAML document that is well-formed but refused (too big, too deep, a duplicated key)."""

    def __init__(self, problem: str, mark, hint: str):
        super().__init__(problem)
        self.problem, self.problem_mark, self.hint = problem, mark, hint


def _children(node) -> list:
    if isinstance(node, yaml.SequenceNode):
        return node.value
    if isinstance(node, yaml.MappingNode):
        return [x for pair in node.value for x in pair]
    return []


class BoundedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses, before building anything, a document that nests
    deeper than :data:`MAX_CONFIG_DEPTH`, holds more than :data:`MAX_CONFIG_VALUES` values
    once its aliases are expanded (an alias ``*a`` repeats all of what ``&a`` marks, so a
    few lines can stand for billions of values), refers to itself through an alias, or
    repeats a key in one mapping."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._aliased = False

    def compose_node(self, parent, index):
        self._depth += 1
        self._aliased = self._aliased or self.check_event(yaml.AliasEvent)
        try:
            if self._depth > MAX_CONFIG_DEPTH:
                raise _Refused(
                    f"the YAML nests more than {MAX_CONFIG_DEPTH} levels deep",
                    self.peek_event().start_mark,
                    "a config nests a few levels; check for unbalanced brackets",
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def compose_mapping_node(self, anchor):
        node = super().compose_mapping_node(anchor)
        seen: dict = {}
        for key, _ in node.value:
            if not isinstance(key, yaml.ScalarNode) or key.tag == "tag:yaml.org,2002:merge":
                continue
            try:
                k = self.construct_object(key)
                hash(k)
            except (yaml.YAMLError, TypeError):
                k = (key.tag, key.value)
            if k in seen:
                raise _Refused(
                    f"duplicate key {shown(k)} (first at line {seen[k].start_mark.line + 1})",
                    key.start_mark,
                    "a key may appear once in a mapping; remove one of them",
                )
            seen[k] = key
        return node

    def get_single_node(self):
        node = super().get_single_node()
        if node is not None:
            _check_expanded(node, self._aliased)
        return node


def _check_expanded(root, aliased: bool) -> None:
    """Refuse a node graph that expands to more than :data:`MAX_CONFIG_VALUES` values or holds
    a cycle; linear in the number of distinct nodes (each is sized once). ``aliased``: whether
    the document uses aliases (for the message)."""
    sizes: dict[int, int] = {}
    open_: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            open_.discard(key)
            size = 1 + sum(sizes[id(c)] for c in _children(node))
            if size > MAX_CONFIG_VALUES and aliased:
                raise _Refused(
                    f"the YAML expands to more than {MAX_CONFIG_VALUES:,} values through its aliases "
                    "(*name repeats everything that &name marks)",
                    node.start_mark,
                    f"a config holds at most {MAX_CONFIG_VALUES:,} values with its aliases expanded; "
                    "remove the nested aliases",
                )
            if size > MAX_CONFIG_VALUES:
                raise _Refused(
                    f"the YAML holds more than {MAX_CONFIG_VALUES:,} values",
                    node.start_mark,
                    "is this the config? long series belong in a log or CSV file",
                )
            sizes[key] = size
            continue
        if key in sizes:
            continue
        if key in open_:
            raise _Refused(
                "an alias refers to a list or mapping that contains it (an endless value)",
                node.start_mark,
                "remove the alias",
            )
        open_.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in _children(node))


def _regular_file(p: Path) -> None:
    """Refuse what is not a regular file (a directory, a FIFO, a device, a socket) before reading:
    reading a FIFO waits for a writer forever."""
    kind = _special_kind(p)
    if kind == "directory":
        raise ConfigError("is a directory, not a config file", where=str(p))
    if kind:
        raise ConfigError(
            f"is a {kind}, not a regular file",
            where=str(p),
            hint="give the path of a YAML file; save piped text to a file first",
        )


def read_yaml(path: str | Path) -> Any:
    """Read one YAML document with :class:`BoundedLoader` (a ``yaml.SafeLoader``); one-line
    ConfigError on any problem, before anything large is built."""
    p = Path(path)
    if not p.exists():
        raise ConfigError("config file not found", where=str(p), hint="check the path")
    _regular_file(p)
    try:
        size = p.stat().st_size
        if size > MAX_CONFIG_BYTES:
            raise ConfigError(
                f"the file is {size:,} bytes; a config is at most {MAX_CONFIG_BYTES:,} bytes",
                where=str(p),
                hint="is this the config? long series belong in a log or CSV file",
            )
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read the file: {exc}", where=str(p)) from None
    try:
        data = yaml.load(text, Loader=BoundedLoader)
    except _Refused as exc:
        mark = exc.problem_mark
        raise ConfigError(
            exc.problem, where=f"{p}:{mark.line + 1}:{mark.column + 1}" if mark else str(p), hint=exc.hint
        ) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        loc = f"{p}:{mark.line + 1}:{mark.column + 1}" if mark else str(p)
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"invalid YAML: {problem}", where=loc, hint="check indentation and colons") from None
    except RecursionError:  # a construct nested beyond the depth check (not expected)
        raise ConfigError(
            "the YAML nests too deeply", where=str(p), hint=f"a config nests at most {MAX_CONFIG_DEPTH} levels"
        ) from None
    if data is None:
        raise ConfigError("the config is empty", where=str(p), hint="see configs/quickstart.yaml for an example")
    if not isinstance(data, dict):
        raise ConfigError(f"the config must be a mapping of keys, got {type(data).__name__}", where=str(p))
    return data
