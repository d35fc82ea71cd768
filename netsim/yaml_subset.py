"""A fast reader of the shape most model files have, with libyaml's exact values and lines.

A big model file is a few block mappings (``nodes:``, ``elements:``) of many one-line entries,
``k12: {type: spring, from: n12, to: n11, k: k}``, in ASCII.  libyaml still makes a Python event
object (with two marks) for every key and value, about a microsecond each, which was most of
the time of reading such a file.  :func:`parse_subset` reads a strict subset of YAML line by
line with regular expressions instead:

- block mappings nested by indentation, keys plain names (``[A-Za-z0-9_][A-Za-z0-9_-]*``), a
  ``key:`` with nothing after it a nested mapping or null, as YAML reads it;
- values on the key's line: plain scalars, quoted text without escapes (``'...'``, ``''`` a
  quote, ``"..."`` without ``\\``), and one-line flow mappings and sequences of those, nested;
- blank lines, comment lines and comments after a value (a line without quotes);
- ASCII text, no tabs, ``\\n`` or ``\\r\\n`` line ends.

Plain scalars are typed by PyYAML's own resolver and safe constructor (once per distinct text),
as :func:`netsim.spec.parse_yaml` types them.  Anything else (block sequences, multi-line
scalars, anchors, tags, duplicate keys, odd indentation, a value its constructor refuses, ...)
is not read at all: the function returns ``None`` and the general reader reads the file, with
its messages.  So the subset gives exactly what the general reader gives, or nothing
(tests/test_yaml_subset.py compares the two on the models, the hostile corpus and random
texts).

The lines come as a :class:`LineMap`: a one-line flow value is stored once, with its line, and
the lines of the keys and items inside it (the same line) are looked up in the data on demand,
rather than half a million tuples being made for the error messages that may never come.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterator, Mapping
from typing import Any

import yaml
from yaml.constructor import SafeConstructor
from yaml.resolver import Resolver

# Plain scalars, conservative: a first character that starts no YAML construct, then (in a
# flow) nothing that ends a flow scalar or starts one; no ':' and no '#' anywhere.
_FIRST = r"(?:[A-Za-z0-9_.+~(/]|-(?=[0-9.]))"
_FLOW_CHAR = r"[A-Za-z0-9_.+~()/*^=$%;<>-]"
_FLOW_PLAIN = rf"{_FIRST}(?:[ ]*{_FLOW_CHAR})*+"  # no trailing blank: YAML drops it
_BLOCK_CHAR = r"[!-\"$-9;-~]"  # printable ASCII but '#' and ':'
_BLOCK_PLAIN = re.compile(rf"{_FIRST}(?:[ ]*{_BLOCK_CHAR})*+")
_KEY = r"[A-Za-z0-9_][A-Za-z0-9_-]*"
_QUOTED = re.compile(r"'((?:[^'\n]|'')*)'|\"([^\"\\\n]*)\"")

_LINE = re.compile(rf"( *)({_KEY}):(?: +(.*))?")
_BLANK = re.compile(r" *(?:#.*)?")
_COMMENT = re.compile(r" +#.*")
# a flow mapping or sequence in the canonical spelling ("k: v, k: v", "a, b"), checked by
# joining what was found back together
_PAIR = re.compile(rf"({_KEY}): ({_FLOW_PLAIN})")
_ITEM = re.compile(_FLOW_PLAIN)
# a flow's tokens in any spacing, one at a time
_TOKEN = re.compile(
    rf" *(?:([{{}}\[\],])|({_KEY}):(?= )|'((?:[^'\n]|'')*)'|\"([^\"\\\n]*)\"|({_FLOW_PLAIN}))"
)

MAX_BLOCK_DEPTH = 8  # nested block mappings read here; deeper ones go to the general reader
MAX_FLOW_DEPTH = 4  # so a file read here nests far less than spec.MAX_DEPTH (20)


class _Decline(Exception):
    """This text is outside the subset: the general reader reads it."""


class _Typed(dict):
    """Plain scalar text -> its value as PyYAML types it (``tag:yaml.org,2002:int``, float,
    bool, null; any other text stays text), each distinct text typed once."""

    def __init__(self) -> None:
        super().__init__()
        self._resolver = Resolver()
        self._constructor = SafeConstructor()
        # the keys inside flow mappings, one object per distinct key (a big file repeats a
        # few keys a million times: less memory, and pydantic finds its fields by identity)
        self.names = _Same()

    def __missing__(self, text: str) -> Any:
        tag = self._resolver.resolve(yaml.ScalarNode, text, (True, False))
        value: Any = text
        if tag in _ATOMS:
            try:
                value = self._constructor.yaml_constructors[tag](
                    self._constructor, yaml.ScalarNode(tag, text)
                )
            except Exception:  # e.g. an int of more digits than Python converts
                raise _Decline from None
        self[text] = value
        return value


_ATOMS = {f"tag:yaml.org,2002:{t}" for t in ("int", "float", "bool", "null")}
_NONE: dict[str, int] = {}


class _Same(dict):
    """Text -> the first equal text seen (a private ``sys.intern``)."""

    def __missing__(self, text: str) -> str:
        self[text] = text
        return text


class LineMap(Mapping):
    """Key path -> 1-based line of every key and sequence item, as :func:`netsim.spec.parse_yaml`
    gives it: ``explicit`` lines, and ``rows``: (path of a mapping) -> {key whose value is a
    one-line flow: its line}, which is also the line of everything inside that value (found in
    ``data``)."""

    def __init__(
        self, data: Any, explicit: dict[tuple, int], rows: dict[tuple, dict[str, int]]
    ) -> None:
        self._data, self._explicit, self._rows = data, explicit, rows

    def __getitem__(self, path: tuple) -> int:
        line = self._explicit.get(path)
        if line is not None:
            return line
        for n in range(len(path), 0, -1):
            line = self._rows.get(path[: n - 1], _NONE).get(path[n - 1])
            if line is not None:
                if n < len(path) and not _inside(self._value(path[:n]), path[n:]):
                    break
                return line
        raise KeyError(path)

    def _value(self, path: tuple) -> Any:
        value = self._data
        for key in path:
            value = value[key]
        return value

    def __iter__(self) -> Iterator[tuple]:
        yield from self._explicit
        for head, keys in self._rows.items():
            for key in keys:
                yield (*head, key)
                yield from _paths(self._value((*head, key)), (*head, key))

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def __bool__(self) -> bool:
        return bool(self._explicit or self._rows)

    def __reduce__(self):
        # pickled (to a sweep's workers) as the plain dict it stands for
        return dict, (dict(self),)


def _inside(value: Any, rest: tuple) -> bool:
    """Whether key path ``rest`` exists in ``value`` (mappings by key, lists by index)."""
    for key in rest:
        if isinstance(value, dict) and key in value:
            value = value[key]
        elif isinstance(value, list) and type(key) is int and 0 <= key < len(value):
            value = value[key]
        else:
            return False
    return True


def _paths(value: Any, path: tuple) -> Iterator[tuple]:
    if isinstance(value, dict | list):
        for key, child in value.items() if isinstance(value, dict) else enumerate(value):
            yield (*path, key)
            yield from _paths(child, (*path, key))


def parse_subset(text: str) -> tuple[dict[str, Any], LineMap] | None:
    """(data, lines) of ``text`` if it is in the subset this module reads, else None."""
    if not text.isascii() or "\t" in text:
        return None
    if "\r" in text:
        text = text.replace("\r\n", "\n")
        if "\r" in text:  # a lone CR ends a line in YAML
            return None
    try:
        return _parse(text)
    except _Decline:
        return None


def _parse(text: str) -> tuple[dict[str, Any], LineMap] | None:
    typed = _Typed()
    data: dict[str, Any] = {}
    explicit: dict[tuple, int] = {}
    rows: dict[tuple, dict[str, int]] = {}
    # the open block mappings, innermost last: (indent, mapping, key path)
    stack: list[tuple[int, dict, tuple]] = [(0, data, ())]
    pending: tuple[dict, str] | None = None  # a "key:" whose value starts on a later line
    match_line, pair_all, item_all = _LINE.fullmatch, _PAIR.findall, _ITEM.findall
    lines = text.split("\n")
    j, count = 0, len(lines)
    while j < count:
        line = lines[j]
        j += 1
        number = j
        if "#" in line:
            if _BLANK.fullmatch(line):
                continue
            if "'" in line or '"' in line:
                return None  # a '#' that may be inside the quotes
            line = _COMMENT.sub("", line, count=1)
            if "#" in line:
                return None
        m = match_line(line)
        if m is None:
            if _BLANK.fullmatch(line):
                continue
            return None
        spaces, key, value = m.groups()
        indent = len(spaces)
        if pending is not None:
            parent, name = pending
            pending = None
            if indent > stack[-1][0]:  # the first key of a nested mapping
                if len(stack) >= MAX_BLOCK_DEPTH:
                    return None
                child: dict[str, Any] = {}
                parent[name] = child
                stack.append((indent, child, (*stack[-1][2], name)))
            else:
                parent[name] = typed[""]  # "key:" and nothing: null, as YAML reads it
        while indent < stack[-1][0]:
            stack.pop()
        top, mapping, where = stack[-1]
        if indent != top or key in mapping:  # no mapping opens here; a duplicate key
            return None
        path = (*where, key)
        value = value.rstrip(" ") if value else ""
        if not value:
            explicit[path] = number
            pending = (mapping, key)
            mapping[key] = None  # its place in the key order; the value comes later
            continue
        first = value[0]
        if first in "{[":  # a one-line flow: its line is that of all inside it
            rows.setdefault(where, {})[key] = number
        if first == "{" and value[-1] == "}":
            inner = value[1:-1]
            pairs = pair_all(inner)
            if ", ".join(map(": ".join, pairs)) == inner:
                mapping[key] = out = {typed.names[k]: typed[v] for k, v in pairs}
                if len(out) != len(pairs):
                    return None
                j = _entries(lines, j, indent, mapping, where, rows, typed)
            else:
                mapping[key] = _flow(value, typed)
        elif first == "[" and value[-1] == "]":
            inner = value[1:-1]
            items = item_all(inner)
            if ", ".join(items) == inner:
                mapping[key] = [typed[v] for v in items]
            else:
                mapping[key] = _flow(value, typed)
        elif first in "{[":
            mapping[key] = _flow(value, typed)
        elif first in "'\"":
            q = _QUOTED.fullmatch(value)
            if q is None:
                return None
            mapping[key] = q.group(1).replace("''", "'") if first == "'" else q.group(2)
            explicit[path] = number
        elif _BLOCK_PLAIN.fullmatch(value):
            mapping[key] = typed[value]
            explicit[path] = number
        else:
            return None
    if pending is not None:
        parent, name = pending
        parent[name] = typed[""]
    if not data:
        return None  # an empty document: the general reader says what it is
    return data, LineMap(data, explicit, rows)


@functools.cache
def _entry(indent: int) -> re.Pattern:
    return re.compile(rf" {{{indent}}}({_KEY}): \{{(.*)\}} *")


def _entries(
    lines: list[str],
    start: int,
    indent: int,
    mapping: dict,
    where: tuple,
    rows: dict[tuple, dict[str, int]],
    typed: _Typed,
) -> int:
    """Read the run of canonical one-line flow mappings from ``lines[start]`` on that continue
    ``mapping`` (at ``indent``, key path ``where``): the bulk of a big model file, read in a
    loop of its own.  Returns the index of the first line it did not read."""
    match, pair_all = _entry(indent).fullmatch, _PAIR.findall
    row = rows.setdefault(where, {})
    names = typed.names
    for j in range(start, len(lines)):
        line = lines[j]
        m = match(line)
        if m is None or "#" in line:
            return j
        key, inner = m.groups()
        pairs = pair_all(inner)
        if key in mapping or ", ".join(map(": ".join, pairs)) != inner:
            return j  # the general loop reads it (and declines a duplicate key)
        mapping[key] = out = {names[k]: typed[v] for k, v in pairs}
        if len(out) != len(pairs):
            raise _Decline
        row[key] = j + 1
    return len(lines)


def _flow(text: str, typed: _Typed) -> Any:
    """The flow collection ``text`` (one line, any spacing) of plain and quoted scalars."""
    tokens = []
    pos, end = 0, len(text)
    while pos < end:
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            raise _Decline
        tokens.append(m.groups())
        pos = m.end()
    value, i = _flow_value(tokens, 0, typed, 1)
    if i != len(tokens):
        raise _Decline
    return value


def _flow_value(tokens: list[tuple], i: int, typed: _Typed, depth: int) -> tuple[Any, int]:
    """(value, index after it) of the flow node that starts at ``tokens[i]``."""
    if i >= len(tokens):
        raise _Decline
    punct, key, single, double, plain = tokens[i]
    if plain is not None:
        return typed[plain], i + 1
    if single is not None:
        return single.replace("''", "'"), i + 1
    if double is not None:
        return double, i + 1
    if punct not in ("{", "[") or depth > MAX_FLOW_DEPTH:
        raise _Decline  # a key where a value goes, a stray ',', ']' or '}', or too deep
    close = "}" if punct == "{" else "]"
    out: Any = {} if punct == "{" else []
    i += 1
    if i < len(tokens) and tokens[i][0] == close:
        return out, i + 1
    while True:
        if punct == "{":
            if i >= len(tokens) or tokens[i][1] is None or tokens[i][1] in out:
                raise _Decline  # not a name key, or a duplicate one
            name = tokens[i][1]
            out[name], i = _flow_value(tokens, i + 1, typed, depth + 1)
        else:
            item, i = _flow_value(tokens, i, typed, depth + 1)
            out.append(item)
        if i >= len(tokens):
            raise _Decline
        if tokens[i][0] == close:
            return out, i + 1
        if tokens[i][0] != ",":
            raise _Decline
        i += 1
