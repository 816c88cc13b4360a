"""Where each value of a YAML document came from: line and column marks by dotted path.

The scenario loader composes the YAML text once into a node tree (PyYAML's
``compose``), builds the plain data from it and, on the same walk, records the
position of every key and value.  Validation then works on plain data and asks
this module where a path such as ``("agvs", 0, "speed")`` was written.

``--set dotted.key=value`` overrides replace a subtree; their values are marked
``--set:N:COL``, with ``N`` the 1-based position of the override among all
``--set`` options and ``COL`` the 1-based column of the value in that option.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.events import AliasEvent
from yaml.resolver import Resolver

from workshop_sim.core import limits
from workshop_sim.core.errors import Diagnostic

#: Where a value sits in a scenario document, by keys and list positions: ``("agvs", 0, "start")``.
KeyPath = tuple[str | int, ...]

#: The file name used for marks of ``--set`` values.
OVERRIDE_FILE = "--set"


@dataclass(frozen=True)
class Mark:
    """A 1-based position in a file (or in the ``--set`` options)."""

    file: str
    line: int
    col: int

    def diagnostic(self, key: KeyPath | str, message: str) -> Diagnostic:
        """A :class:`~workshop_sim.core.errors.Diagnostic` at this position.

        Examples
        --------
        >>> str(Mark("s.yaml", 3, 5).diagnostic(("agvs", 0, "speed"), "must be positive"))
        's.yaml:3:5: agvs.0.speed: must be positive'
        """
        return Diagnostic(self.file, self.line, self.col, dotted(key), message)


def dotted(path: KeyPath | str) -> str:
    """A path as a dotted key; the empty path is the whole ``document``.

    Examples
    --------
    >>> dotted(("tasks", 2, "dropoff")), dotted(())
    ('tasks.2.dropoff', 'document')
    """
    if isinstance(path, str):
        return path
    return ".".join(str(p) for p in path) if path else "document"


@dataclass
class MarkedDocument:
    """Plain YAML data plus the mark of every value and every mapping key.

    ``values[path]`` is where the value at ``path`` starts; ``keys[path]`` is
    where the mapping key introducing it starts; ``first_row[path]`` is the
    1-based line of the first content line of a literal (``|``) block
    scalar, so that rows of a grid can be pointed at.
    """

    data: Any
    file: str
    values: dict[KeyPath, Mark] = field(default_factory=dict)
    keys: dict[KeyPath, Mark] = field(default_factory=dict)
    first_row: dict[KeyPath, int] = field(default_factory=dict)
    problems: list[Diagnostic] = field(default_factory=list)
    lines: list[str] = field(default_factory=list, repr=False)

    def copy(self) -> MarkedDocument:
        """An independent copy: the data is deep-copied, the (immutable) marks are shared.

        Examples
        --------
        >>> doc = compose("a: {b: 1}\\n")
        >>> other = doc.copy()
        >>> other.data["a"]["b"] = 2
        >>> doc.data, other.value_mark(("a", "b")) == doc.value_mark(("a", "b"))
        ({'a': {'b': 1}}, True)
        """
        return MarkedDocument(
            copy.deepcopy(self.data),
            self.file,
            dict(self.values),
            dict(self.keys),
            dict(self.first_row),
            list(self.problems),
            self.lines,
        )

    def source_line(self, line: int) -> str | None:
        """The text of 1-based ``line`` of the source, if known."""
        return self.lines[line - 1] if 0 < line <= len(self.lines) else None

    def value_mark(self, path: Sequence[str | int]) -> Mark:
        """The mark of ``path``, or of its nearest marked ancestor (e.g. for a missing key)."""
        path = tuple(path)
        for n in range(len(path), -1, -1):
            mark = self.values.get(path[:n])
            if mark is not None:
                return mark
        return Mark(self.file, 1, 1)

    def key_mark(self, path: Sequence[str | int]) -> Mark:
        """The mark of the key that introduces ``path``, else of the value."""
        return self.keys.get(tuple(path)) or self.value_mark(path)

    def at(self, path: Sequence[str | int], message: str, *, on_key: bool = False) -> Diagnostic:
        """A diagnostic for ``path``, placed on its value (or its key if ``on_key``)."""
        mark = self.key_mark(path) if on_key else self.value_mark(path)
        return mark.diagnostic(tuple(path), message)


# -- the YAML loader: numbers as people write them, resources counted while composing --


class _Resolver(Resolver):
    """YAML 1.1 types, plus floats without a dot (``1e2``, ``1e-3``) as in YAML 1.2."""


_Resolver.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


class LimitError(yaml.MarkedYAMLError):
    """A documented limit exceeded while composing (too many values, too deep, a cycle)."""


class UnreadableValueError(LimitError):
    """A scalar that PyYAML resolves (an integer, a timestamp) but cannot build.

    Reported like a limit: one line at the value, and nothing else of the file
    is checked, since the document could not be read.
    """


class _CountingComposer(Composer):
    """PyYAML's composer, counting values as if aliases were expanded, and nesting depth.

    An alias costs the size of the node it names, so that a "billion laughs"
    document is refused as soon as its expansion passes
    :data:`~workshop_sim.core.limits.MAX_NODES`, in time proportional to its text; an
    alias to a node still being composed (a cycle) is refused outright.
    """

    def __init__(self) -> None:
        super().__init__()
        self._open: list[list[int]] = []  # per open node: [size of children, height]
        self._anchored: dict[int, tuple[int, int]] = {}  # id(node) -> (size, height)

    def compose_node(self, parent: Any, index: Any) -> Any:
        mark = self.peek_event().start_mark
        if self.check_event(AliasEvent):
            name = self.peek_event().anchor
            node = super().compose_node(parent, index)
            done = self._anchored.get(id(node))
            if done is None:
                raise LimitError(None, None, f"alias *{name} refers to itself", mark)
            self._count(*done, mark)
            return node
        if len(self._open) >= limits.MAX_DEPTH:
            raise LimitError(
                None,
                None,
                f"nested deeper than {limits.MAX_DEPTH} levels (a documented limit)",
                mark,
            )
        anchor = self.peek_event().anchor
        self._open.append([0, 0])
        node = super().compose_node(parent, index)
        size, height = self._open.pop()
        if anchor is not None:
            self._anchored[id(node)] = (size + 1, height + 1)
        self._count(size + 1, height + 1, mark)
        return node

    def _count(self, size: int, height: int, mark: yaml.Mark) -> None:
        if size > limits.MAX_NODES:
            raise LimitError(
                None,
                None,
                f"more than {limits.MAX_NODES} values once aliases are expanded "
                "(a documented limit)",
                mark,
            )
        if height > limits.MAX_DEPTH:
            raise LimitError(
                None,
                None,
                f"nested deeper than {limits.MAX_DEPTH} levels once aliases are expanded "
                "(a documented limit)",
                mark,
            )
        if self._open:
            top = self._open[-1]
            top[0] += size
            top[1] = max(top[1], height)
            if top[0] > limits.MAX_NODES:
                self._count(top[0], 0, mark)


from yaml.parser import Parser  # noqa: E402
from yaml.reader import Reader  # noqa: E402
from yaml.scanner import Scanner  # noqa: E402


class _PyLoader(Reader, Scanner, Parser, _CountingComposer, SafeConstructor, _Resolver):
    """The pure-Python loader: its syntax messages and positions are the ones reported."""

    def __init__(self, text: str) -> None:
        Reader.__init__(self, text)
        Scanner.__init__(self)
        Parser.__init__(self)
        _CountingComposer.__init__(self)
        SafeConstructor.__init__(self)
        _Resolver.__init__(self)


try:  # libyaml parses several times faster; composing and counting stay ours
    from yaml.cyaml import CParser

    class _FastLoader(_CountingComposer, CParser, SafeConstructor, _Resolver):  # type: ignore[misc]
        def __init__(self, text: str) -> None:
            CParser.__init__(self, text)
            _CountingComposer.__init__(self)
            SafeConstructor.__init__(self)
            _Resolver.__init__(self)

except ImportError:  # pragma: no cover - PyYAML built without libyaml
    _FastLoader = _PyLoader  # type: ignore[misc]


def _single_node(text: str) -> tuple[Any, yaml.Node | None]:
    """The loader and the composed node of ``text``; errors are the pure-Python loader's."""
    loader = _FastLoader(text)
    try:
        return loader, loader.get_single_node()
    except LimitError:
        raise
    except yaml.YAMLError:
        if _FastLoader is _PyLoader:
            raise
    # Re-read slowly, only on a syntax error, for PyYAML's clearer message and mark.
    slow = _PyLoader(text)
    return slow, slow.get_single_node()


def _mark(file: str, m: yaml.Mark, line: int | None = None, col0: int = 0) -> Mark:
    return Mark(file, m.line + 1 if line is None else line, m.column + 1 + col0)


def _walk(
    loader: Any,
    node: yaml.Node,
    path: KeyPath,
    doc: MarkedDocument,
    file: str,
    line: int | None,
    col0: int,
) -> Any:
    doc.values[path] = _mark(file, node.start_mark, line, col0)
    if isinstance(node, yaml.MappingNode):
        loader.flatten_mapping(node)  # resolves "<<" merge keys like the constructor does
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            key = _construct(loader, key_node)
            if not isinstance(key, str | int | float | bool) and key is not None:
                key = str(key)
            child = (*path, key)
            key_mark = _mark(file, key_node.start_mark, line, col0)
            if key in out:
                doc.problems.append(
                    key_mark.diagnostic(child, "duplicate key; each key may appear only once")
                )
            doc.keys[child] = key_mark
            out[key] = _walk(loader, value_node, child, doc, file, line, col0)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [
            _walk(loader, item, (*path, i), doc, file, line, col0)
            for i, item in enumerate(node.value)
        ]
    # Only a literal block keeps one grid row per source line; a folded one joins them.
    if isinstance(node, yaml.ScalarNode) and node.style == "|" and line is None:
        doc.first_row[path] = node.start_mark.line + 2
    return _construct(loader, node)


def _construct(loader: Any, node: yaml.Node) -> Any:
    """The value of a scalar ``node``; a value PyYAML resolves but cannot build is a YAML error.

    An integer longer than Python's digit limit (``sys.get_int_max_str_digits()``,
    4300 by default) and a timestamp with no such date (``2001-13-45``) resolve
    to ``int`` and ``timestamp`` and then fail in the constructor.

    Examples
    --------
    >>> print(*compose("seed: 2001-13-45\\n", "s.yaml").problems)
    s.yaml:1:7: yaml: cannot read this value: month must be in 1..12
    """
    try:
        return loader.construct_object(node, deep=True)
    except (ValueError, OverflowError) as exc:
        reason = str(exc).split(";")[0]  # int()'s message goes on to suggest a Python call
        raise UnreadableValueError(
            None, None, f"cannot read this value: {reason}", node.start_mark
        ) from None


def _compose(
    text: str, file: str, line: int | None = None, col0: int = 0
) -> tuple[MarkedDocument, bool]:
    """Compose ``text``; returns the document and whether it held a YAML node at all."""
    doc = MarkedDocument(None, file, lines=text.splitlines() if line is None else [])
    loader = None
    try:
        loader, node = _single_node(text)
        if node is not None:
            doc.data = _walk(loader, node, (), doc, file, line, col0)
    except LimitError as exc:
        mark = exc.problem_mark
        where = _mark(file, mark, line, col0) if mark else Mark(file, line or 1, col0 + 1)
        doc.problems.append(where.diagnostic("yaml", str(exc.problem)))
        return doc, False
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = _mark(file, mark, line, col0) if mark else Mark(file, line or 1, col0 + 1)
        what = exc.problem or "invalid YAML"
        if exc.context:
            what += f" ({exc.context})"
        doc.problems.append(where.diagnostic("yaml", f"syntax error: {what}"))
        return doc, False
    except yaml.YAMLError as exc:
        doc.problems.append(Mark(file, line or 1, col0 + 1).diagnostic("yaml", str(exc)))
        return doc, False
    finally:
        if loader is not None:
            loader.dispose()
    return doc, node is not None


def compose(text: str, file: str = "<string>") -> MarkedDocument:
    """Parse YAML ``text`` into a :class:`MarkedDocument`.

    Syntax errors and duplicate keys are collected in ``problems`` rather than
    raised, so that the caller can report them with everything else.

    Examples
    --------
    >>> doc = compose("name: x\\nagvs:\\n  - {id: A, speed: 2}\\n", "s.yaml")
    >>> doc.data["agvs"][0]["speed"]
    2
    >>> doc.value_mark(("agvs", 0, "speed")), doc.key_mark(("agvs",)).line
    (Mark(file='s.yaml', line=3, col=20), 2)
    >>> print(*compose("a: [1,\\n", "bad.yaml").problems)  # doctest: +ELLIPSIS
    bad.yaml:2:1: yaml: syntax error: expected the node content, but found '<stream end>' ...
    """
    return _compose(text, file)[0]


def split_key(key: str, data: Any) -> list[str | int]:
    """The path of ``dotted.key`` in ``data``: parts that index a list become integers.

    Raises ``ValueError``, saying why, when a list is indexed by something else
    or the key has more levels than a scenario may nest
    (:data:`~workshop_sim.core.limits.MAX_DEPTH`).

    Examples
    --------
    >>> split_key("agvs.0.speed", {"agvs": [{"speed": 1}]}), split_key("fleet.count", {})
    (['agvs', 0, 'speed'], ['fleet', 'count'])
    >>> split_key("agvs.first", {"agvs": []})
    Traceback (most recent call last):
    ValueError: a list is indexed by an integer
    """
    levels = key.count(".") + 1
    if levels > limits.MAX_DEPTH:
        raise ValueError(
            f"a key of {levels} levels is nested deeper than {limits.MAX_DEPTH} levels "
            "(a documented limit)"
        )
    parts: list[str | int] = []
    node = data
    for raw in key.split("."):
        part: str | int = raw
        if isinstance(node, list):
            try:
                part = int(raw)
            except ValueError:
                raise ValueError("a list is indexed by an integer") from None
        parts.append(part)
        if isinstance(node, dict):
            node = node.get(part)
        elif isinstance(node, list) and isinstance(part, int) and -len(node) <= part < len(node):
            node = node[part]
        else:
            node = None
    return parts


def apply_overrides(doc: MarkedDocument, overrides: Sequence[str]) -> None:
    """Apply ``dotted.key=value`` overrides in place; problems go to ``doc.problems``.

    The value is parsed as YAML.  Integer parts index lists (``agvs.0.speed=2``);
    missing mapping levels are created.

    Examples
    --------
    >>> doc = compose("simulation: {until: 10}\\nagvs: [{id: A}]\\n", "s.yaml")
    >>> apply_overrides(doc, ["simulation.until=50", "agvs.0.speed=[oops"])
    >>> doc.data["simulation"], doc.value_mark(("simulation", "until"))
    ({'until': 50}, Mark(file='--set', line=1, col=18))
    >>> print(*doc.problems)  # doctest: +ELLIPSIS
    --set:2:19: agvs.0.speed: syntax error: expected ',' or ']', but got '<stream end>' ...
    """
    for n, option in enumerate(overrides, start=1):
        key, sep, text = option.partition("=")
        key = key.strip()
        if not sep or not key:
            doc.problems.append(
                Mark(OVERRIDE_FILE, n, 1).diagnostic(option or "--set", "expected dotted.key=value")
            )
            continue
        col0 = len(option) - len(option.partition("=")[2])
        if not isinstance(doc.data, dict):
            doc.data = {} if doc.data is None else doc.data
        try:
            path = tuple(split_key(key, doc.data))
        except ValueError as exc:
            doc.problems.append(Mark(OVERRIDE_FILE, n, 1).diagnostic(key, str(exc)))
            continue
        sub, has_node = _compose(text, OVERRIDE_FILE, line=n, col0=col0)
        if sub.problems:
            doc.problems.extend(
                Mark(p.file, p.line, p.col).diagnostic(path, p.message) for p in sub.problems
            )
            continue
        set_mark = Mark(OVERRIDE_FILE, n, 1)
        problem = graft(doc, path, sub.data if has_node else None, sub, (), set_mark)
        if problem:
            doc.problems.append(set_mark.diagnostic(path, problem))


def graft(
    doc: MarkedDocument,
    path: KeyPath,
    value: Any,
    source: MarkedDocument,
    source_path: KeyPath,
    key_mark: Mark,
) -> str | None:
    """Set ``value`` at ``path`` of ``doc``, with the marks it has at ``source_path`` of ``source``.

    Messages about the grafted value then point into ``source`` (an override,
    a sweep file), and its key points at ``key_mark``.  Returns why the value
    cannot be set, or ``None``.

    Examples
    --------
    >>> doc = compose("name: x\\nsimulation: {until: 10}\\n", "s.yaml")
    >>> sweep = compose("factors:\\n  simulation.until: [20, 30]\\n", "w.yaml")
    >>> key = sweep.key_mark(("factors", "simulation.until"))
    >>> graft(doc, ("simulation", "until"), 30, sweep, ("factors", "simulation.until", 1), key)
    >>> doc.data["simulation"], doc.value_mark(("simulation", "until"))
    ({'until': 30}, Mark(file='w.yaml', line=2, col=26))
    """
    problem = _set(doc.data, path, value)
    if problem:
        return problem
    for k in range(1, len(path)):
        if path[:k] not in doc.values:  # levels the graft created
            doc.values[path[:k]] = doc.keys[path[:k]] = key_mark
    for table in (doc.values, doc.keys, doc.first_row):
        for old in [p for p in table if p[: len(path)] == path]:
            del table[old]
    n = len(source_path)
    for table, into in ((source.values, doc.values), (source.keys, doc.keys)):
        for sub_path, mark in table.items():
            if sub_path[:n] == source_path:
                into[path + sub_path[n:]] = mark
    doc.keys[path] = key_mark
    return None


def _set(data: Any, path: KeyPath, value: Any) -> str | None:
    node = data
    for i, part in enumerate(path):
        last = i == len(path) - 1
        if isinstance(node, dict):
            if last:
                node[part] = value
            else:
                if not isinstance(node.get(part), dict | list):
                    node[part] = {}
                node = node[part]
        elif isinstance(node, list):
            assert isinstance(part, int)
            if not -len(node) <= part < len(node):
                return f"index {part} is out of range (the list has {len(node)} items)"
            if last:
                node[part] = value
            else:
                node = node[part]
        else:
            return f"cannot set a key inside a {type(node).__name__}"
    return None
