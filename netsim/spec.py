"""Model files: reading, validating and building them.

The format's pydantic models are in :mod:`netsim.schema`; the usual file is validated to the
same values without pydantic by :mod:`netsim.plainspec`.  Defaults live in the element registry
and in :data:`netsim.plainspec.SIMULATE_DEFAULTS`.

A model file::

    name: maxwell-pole
    description: Ford Fiesta 873 kg into a rigid pole at 35 km/h (paper section 7.2)
    parameters: {m: 873 kg}                 # named values, usable wherever a quantity goes
    nodes:
      car:   {mass: m, v0: 35 km/h}
      joint: {}                             # zero-mass node
      pole:  {fixed: true}
    elements:
      damper: {type: damper, from: car, to: joint, c: 19546 N*s/m}
      crush:  {type: spring, from: joint, to: pole, k: 578171 N/m}
    simulate: {t_end: 0.3 s, dt: 0.1 ms}

Quantities are SI numbers, strings with units (read by the strict grammar of
:mod:`netsim.units`, converted by pint and checked for dimension) or names from ``parameters``.
Names of nodes and elements start with a letter or ``_`` and hold letters, digits, ``_`` and
``-``: they become the ``NODE.x`` columns of the results.

A model file is read once (libyaml where present), with the line of every key kept for the
messages.  It is UTF-8 text of at most ``MAX_MODEL_BYTES``, one YAML document of plain data:
mappings with name keys, lists, text, numbers, booleans and null, nested at most ``MAX_DEPTH``
deep.  Aliases, tags other than the plain ones and complex keys are refused, each with one line
that names the file and the line.  The element schema is generated from the element registry, so
every element type (built-in or from an entry point) documents its ports, parameters, units and
defaults in ``netsim schema`` without a second description anywhere.
"""

from __future__ import annotations

import difflib
import keyword
import math
import operator
import os
import re
import stat
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from yaml.constructor import SafeConstructor
from yaml.resolver import Resolver

from netsim import curves, timefunc
from netsim.assemble import check_links
from netsim.bulk import paused_gc
from netsim.elements import element_types
from netsim.errors import KeyPathError, NetsimError, ReductionError
from netsim.network import Network
from netsim.plainspec import Plain, plain_spec
from netsim.solve import METHODS
from netsim.units import shorten, split_quantity, to_si
from netsim.yaml_subset import parse_subset

if TYPE_CHECKING:
    from pydantic import BaseModel

    from netsim.schema import NodeSpec


def _no_bool_message(value: bool) -> str:
    return f"expected a number, got {str(value).lower()}"


def _port_field(port: str) -> str:
    return f"{port}_" if keyword.iskeyword(port) else port


# ---------------------------------------------------------------------------------------------
# Reading: bounded, UTF-8, plain YAML data, and the line of every key, in one pass
# ---------------------------------------------------------------------------------------------
MAX_MODEL_BYTES = 10 * 2**20  # a model of 100,000 elements is about 8 MB
MAX_DEPTH = 20  # a model file nests 4 levels deep
_PLAIN_TAGS = {
    f"tag:yaml.org,2002:{t}" for t in ("str", "int", "float", "bool", "null", "seq", "map")
}
# what YAML forbids in a stream (PyYAML's Reader.NON_PRINTABLE)
_NON_PRINTABLE = re.compile(
    "[^\x09\x0a\x0d\x20-\x7e\x85\xa0-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]"
)


class _Refused(Exception):
    """A YAML construct that model files do not allow, with the mark of where it starts."""

    def __init__(self, message: str, mark) -> None:
        self.message, self.mark = message, mark


class _PythonLoader(
    yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser, SafeConstructor, Resolver
):
    """PyYAML's pure-Python scanner and parser (the events), resolver and safe constructor."""

    def __init__(self, text: str) -> None:
        yaml.reader.Reader.__init__(self, text)
        yaml.scanner.Scanner.__init__(self)
        yaml.parser.Parser.__init__(self)
        SafeConstructor.__init__(self)
        Resolver.__init__(self)


_Loader: type = _PythonLoader
try:  # libyaml scans and parses in C (10x faster); the events are composed by _compose
    from yaml.cyaml import CParser as _CParser

    class _CLoader(_CParser, SafeConstructor, Resolver):
        """libyaml's scanner and parser (the events), PyYAML's resolver and safe constructor."""

        def __init__(self, text: str) -> None:
            _CParser.__init__(self, text)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)

    _Loader = _CLoader
except ImportError:  # PyYAML built without libyaml
    pass


def _read_text(path: Path) -> str:
    """The file's text: at most MAX_MODEL_BYTES, UTF-8 (a BOM is allowed), no binary data."""
    source = str(path)
    try:
        with open(path, "rb") as fh:
            mode = os.fstat(fh.fileno()).st_mode
            if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
                raise NetsimError("is a device, not a model file", source)
            raw = fh.read(MAX_MODEL_BYTES + 1)  # a pipe may never end: read no more than this
    except OSError as exc:
        raise NetsimError(f"cannot read model file: {exc.strerror}", source) from None
    if len(raw) > MAX_MODEL_BYTES:
        raise NetsimError(
            f"more than {MAX_MODEL_BYTES // 2**20} MB: too large for a model file (is this "
            "the right file?)",
            source,
        )
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise NetsimError("the file is UTF-16 text; save it as UTF-8", source)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise NetsimError(
            f"not UTF-8 text (byte 0x{raw[exc.start]:02x}: binary data, or another encoding "
            "such as Latin-1); model files are UTF-8: save it as UTF-8 (e.g. iconv -f latin1 "
            "-t utf-8)",
            f"{source}:{line}",
        ) from None
    bad = _NON_PRINTABLE.search(text)
    if bad:
        line = text.count("\n", 0, bad.start()) + 1
        what = (
            "binary data or UTF-16 text without a BOM (a NUL byte)"
            if bad.group() == "\0"
            else f"character U+{ord(bad.group()):04X}, which YAML does not allow"
        )
        raise NetsimError(f"{what}: this is not a YAML model file", f"{source}:{line}")
    return text


def parse_yaml(text: str, source: str) -> tuple[Any, Mapping[tuple, int]]:
    """Plain data of one YAML document, and key path -> 1-based line of every key and item.

    Only mappings with text keys, sequences and plain scalars (text, numbers, booleans, null)
    are accepted; every refusal is a one-line NetsimError with ``source:line``.  A text of the
    shape big model files have is read by :mod:`netsim.yaml_subset` (the same values and
    lines, several times faster); the rest by libyaml's events.
    """
    subset = parse_subset(text)
    if subset is not None:
        return subset
    loader = _Loader(text)
    try:
        with paused_gc():  # millions of containers, no cycles: see netsim.bulk
            data, lines, refusal = _compose(loader, source)
    except _Refused as exc:
        raise NetsimError(exc.message, f"{source}:{exc.mark.line + 1}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{source}:{mark.line + 1}" if mark else source
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        if isinstance(exc, yaml.composer.ComposerError) and exc.context:
            problem = f"{exc.context}, {problem}"  # "expected a single document ..."
        if "maximum nesting depth" in problem:  # PyYAML >= 6.0.4 checks depth itself
            raise NetsimError(
                f"nesting deeper than {MAX_DEPTH} levels (a model file needs 4)", where
            ) from None
        raise NetsimError(
            f"YAML syntax error: {problem} (check indentation and quoting)", where
        ) from None
    finally:
        loader.dispose()
    if refusal is not None:
        raise refusal
    return data, lines


_KEY = object()  # a mapping's frame waits for a key
_SEQUENCE = object()  # the frame of a sequence
_CONSTRUCTED = _PLAIN_TAGS - {"tag:yaml.org,2002:str"}
_ATOMS = {f"tag:yaml.org,2002:{t}" for t in ("int", "float", "bool", "null")}


def _compose(loader, source: str) -> tuple[Any, dict[tuple, int], NetsimError | None]:
    """(data, lines, refusal of the data) from the parser's events, in one pass: a stack of the
    open collections, no tree of nodes.

    What plain data does not need is refused at its event by :func:`_check` (``_Refused``),
    before anything is built.  The data's own refusals (a list or mapping as a key, a duplicate
    key, a scalar its tag cannot read) are those of the first in document order, returned
    rather than raised: a refusal of the stream found later comes first, as when the whole
    document was composed before it was built.
    """
    get = loader.get_event
    resolve = loader.resolve
    lines: dict[tuple, int] = {}
    anchors: dict[str, Any] = {}  # anchor -> start mark of its node
    atoms: dict[tuple, Any] = {}  # (tag, text) -> number, boolean or null
    plain: dict[str, Any] = {}  # a plain scalar's value: a function of its text alone
    refusal: NetsimError | None = None
    data: Any = None

    def value_of(ev, *path: Any) -> Any:
        """The scalar of ``ev`` at key ``path`` (a tuple made only for a refusal)."""
        nonlocal refusal
        tag, value = ev.tag, ev.value
        if tag is None or tag == "!":
            tag = resolve(yaml.ScalarNode, value, ev.implicit)
        if tag not in _CONSTRUCTED:
            return value  # text, and what YAML 1.1 would make a date or a merge key
        try:
            return _construct(loader, atoms, tag, ev)
        except Exception:  # what a scalar's constructor raises is not ours to know
            kind = tag.rsplit(":", 1)[-1]
            where = path[0] + path[1:]
            refusal = _refusal(f"cannot read {shorten(value)} as {kind}", ev, where, source)

    get()  # STREAM-START
    if isinstance(loader.peek_event(), yaml.StreamEndEvent):
        get()
        return None, lines, None
    document = get()  # DOCUMENT-START
    # the open collections, innermost last: [container (None once refused), key path, state],
    # the state _SEQUENCE, or for a mapping _KEY (a key comes next) or the key of the value
    stack: list[list] = []
    ev = get()
    while True:
        cls = type(ev)
        if cls is _MAP_END or cls is _SEQ_END:
            stack.pop()
            if not stack:
                break
            ev = get()
            continue
        if cls is _ALIAS or ev.tag is not None or ev.anchor is not None or len(stack) >= MAX_DEPTH:
            _check(ev, anchors, len(stack))
        if not stack:  # the root
            if cls is _SCALAR:
                data = value_of(ev, ())
                break
            data = {} if cls is _MAP_START else []
            stack.append([data, (), _KEY if cls is _MAP_START else _SEQUENCE])
            ev = get()
            continue
        frame = stack[-1]
        parent, ppath, state = frame
        if refusal is not None:  # only the stream's own refusals are looked for now
            if cls is not _SCALAR:
                stack.append([None, ppath, _SEQUENCE])
            ev = get()
            continue
        if state is _KEY:
            if cls is not _SCALAR:
                refusal = _refusal(
                    "a mapping key must be a name, not a list or mapping", ev, ppath, source
                )
                stack.append([None, ppath, _SEQUENCE])
                ev = get()
                continue
            k = ev.value  # keys are names: "1" or "yes" stay text
            path = ppath + (k,)
            if k in parent:
                refusal = NetsimError(
                    f"duplicate key '{k}' (first at line {lines[path]}); names must be unique",
                    f"{source}:{ev.start_mark.line + 1} {'.'.join(map(str, path))}",
                )
            else:
                lines[path] = ev.start_mark.line + 1
                frame[2] = k
            ev = get()
            continue
        if state is _SEQUENCE:
            slot = len(parent)
            lines[ppath + (slot,)] = ev.start_mark.line + 1
        else:
            slot = state
            frame[2] = _KEY
        if cls is _SCALAR:
            if ev.tag is None and ev.implicit[0]:  # a plain scalar: its value is its text's
                value = plain.get(ev.value, _KEY)
                if value is _KEY:
                    value = value_of(ev, ppath, slot)
                    if refusal is None:
                        plain[ev.value] = value
            else:
                value = value_of(ev, ppath, slot)
        else:
            value = {} if cls is _MAP_START else []
            stack.append([value, ppath + (slot,), _KEY if cls is _MAP_START else _SEQUENCE])
        if state is _SEQUENCE:
            parent.append(value)
        else:
            parent[slot] = value
        ev = get()
    get()  # DOCUMENT-END
    ev = get()
    if not isinstance(ev, yaml.StreamEndEvent):
        raise yaml.composer.ComposerError(
            "expected a single document in the stream",
            document.start_mark,
            "but found another document",
            ev.start_mark,
        )
    return data, lines, refusal


_SCALAR, _ALIAS = yaml.ScalarEvent, yaml.AliasEvent
_MAP_START, _MAP_END = yaml.MappingStartEvent, yaml.MappingEndEvent
_SEQ_END = yaml.SequenceEndEvent


def _check(ev, anchors: dict[str, Any], depth: int) -> None:
    """Refuse, at the node that ``ev`` starts (``depth`` collections deep), what plain data
    does not need, before it is built: aliases (a self-referencing one never ends, a "billion
    laughs" one takes gigabytes), tags other than the plain ones and nesting deeper than
    MAX_DEPTH; and, as PyYAML's composer does, a duplicate anchor (else: the anchor is kept)."""
    if type(ev) is _ALIAS:
        raise _Refused(
            f"YAML alias '*{ev.anchor}' is not allowed in a model file (write the value out "
            "where it is used)",
            ev.start_mark,
        )
    tag = ev.tag
    if tag is not None and tag != "!" and tag not in _PLAIN_TAGS:
        shown = tag.replace("tag:yaml.org,2002:", "!!")
        raise _Refused(
            f"YAML tag '{shown}' is not allowed in a model file (write plain numbers, text, "
            "lists and mappings; quote text that starts with '!')",
            ev.start_mark,
        )
    if depth >= MAX_DEPTH:
        raise _Refused(
            f"nesting deeper than {MAX_DEPTH} levels (a model file needs 4)", ev.start_mark
        )
    anchor = ev.anchor
    if anchor is not None:
        if anchor in anchors:
            raise yaml.composer.ComposerError(
                f"found duplicate anchor {anchor!r}; first occurrence",
                anchors[anchor],
                "second occurrence",
                ev.start_mark,
            )
        anchors[anchor] = ev.start_mark


def _refusal(message: str, event, path: tuple, source: str) -> NetsimError:
    """The refusal of the node that ``event`` starts, at key ``path``."""
    where = f"{source}:{event.start_mark.line + 1}"
    return NetsimError(message, f"{where} {'.'.join(map(str, path))}" if path else where)


def _construct(loader, atoms: dict[tuple, Any], tag: str, event) -> Any:
    """The value of a scalar that is not text, by PyYAML's safe constructor; numbers, booleans
    and nulls once per (tag, text): a model repeats the same few many times."""
    node = yaml.ScalarNode(tag, event.value, event.start_mark, event.end_mark)
    if tag not in _ATOMS:  # !!seq or !!map on a scalar: what SafeConstructor makes of it
        return loader.construct_object(node)
    key = (tag, event.value)
    if key not in atoms:
        atoms[key] = loader.yaml_constructors[tag](loader, node)
    return atoms[key]


@dataclass
class Model:
    """A validated model file: its spec, where it came from, and the line of every key."""

    spec: BaseModel | Plain  # netsim.schema's pydantic model, or netsim.plainspec's same values
    source: str = "<model>"
    lines: Mapping[tuple, int] | None = None
    overridden: frozenset[tuple] = frozenset()  # key paths given with --set, not in the file

    def where(self, *path: Any) -> str:
        """``file:line key.path`` for error messages (the nearest enclosing key's line), or
        ``--set key.path`` for a value given on the command line."""
        lines = self.lines or {}
        p = tuple(path)
        if any(p[:n] in self.overridden for n in range(1, len(p) + 1)):
            return f"--set {'.'.join(map(str, path))}"
        while p and p not in lines:
            p = p[:-1]
        loc = f"{self.source}:{lines[p]}" if p in lines else self.source
        return f"{loc} {'.'.join(map(str, path))}" if path else loc

    # -- quantities ---------------------------------------------------------------------------
    def quantity(self, value: Any, unit: str, *path: Any) -> float:
        """``value`` (number, quantity string or parameter name) in SI ``unit``; errors name
        the key ``path`` with its file:line."""
        try:
            return self._si(value, unit)
        except NetsimError as exc:  # the place is looked up for a message only
            raise exc.located(self.where(*path)) from None

    def _quantity_at(self, value: Any, unit: str, where: str) -> float:
        try:
            return self._si(value, unit)
        except NetsimError as exc:
            raise exc.located(where) from None

    def _si(self, value: Any, unit: str) -> float:
        """``value`` (number, quantity string or parameter name) in SI ``unit``; the error
        names no place."""
        params = self.spec.parameters
        if isinstance(value, str) and value.strip() in params:
            value = params[value.strip()]
        try:
            return to_si(value, unit)
        except NetsimError:
            if isinstance(value, str) and value.strip().isidentifier():
                close = difflib.get_close_matches(value.strip(), list(params), n=1)
                hint = (
                    f"did you mean '{close[0]}'?"
                    if close
                    else (f"declare it under parameters (known: {', '.join(params) or 'none'})")
                )
                raise NetsimError(f"unknown parameter '{value}' ({hint})") from None
            raise

    @property
    def folder(self) -> Path:
        """The folder relative paths in the model (a curve's ``file:``) start from: the model
        file's, or the working directory for a model that comes from no file."""
        if self.source.startswith("<") and self.source.endswith(">"):
            return Path.cwd()
        return Path(self.source).parent

    def curve(
        self, value: Any, *path: Any, form: curves.Form = curves.DEFLECTION
    ) -> np.ndarray:
        """The table ``value`` of ``form`` at key ``path`` as an array (2, n) in SI (see
        :mod:`netsim.curves`); errors name ``file:line elements.E.curve.force[2]``."""
        try:
            return curves.read_curve(value, self.folder, self._si, form)
        except KeyPathError as exc:
            raise self._inside(exc, path) from None

    def function(self, value: Any, unit: str, *path: Any) -> Any:
        """The ``kind="function"`` value at key ``path`` in SI ``unit``: a constant (float) or
        a :class:`~netsim.timefunc.TimeFunction`; errors name ``file:line
        elements.E.F.table.t[2]``."""
        try:
            return timefunc.read_function(value, unit, self.folder, self._si, str(path[-1]))
        except KeyPathError as exc:
            raise self._inside(exc, path) from None

    def _inside(self, exc: KeyPathError, path: tuple) -> NetsimError:
        """``exc`` raised inside the value at ``path``, located at ``file:line`` of its key."""
        full = (*path, *exc.path)
        dotted = ".".join(map(str, full))
        loc = self.where(*full)
        return NetsimError(exc.message, loc[: len(loc) - len(dotted)] + curves.key_path(full))

    def _prescribed(self, name: str, node: NodeSpec) -> dict[str, Any]:
        """``{kind: time function}`` of a driven node, exactly one kind given."""
        given = {k: v for k, v in node.prescribed.model_dump().items() if v is not None}
        where = self.where("nodes", name, "prescribed")
        if len(given) != 1:
            raise NetsimError(
                "give exactly one of position, velocity or acceleration, got "
                f"{', '.join(given) or 'none'}",
                where,
            )
        if node.fixed:
            raise NetsimError(
                "a node cannot be both fixed and prescribed: drop fixed, or the motion", where
            )
        ((kind, raw),) = given.items()
        unit = {"position": "m", "velocity": "m/s", "acceleration": "m/s^2"}[kind]
        return {kind: self.function(raw, unit, "nodes", name, "prescribed", kind)}

    # -- building -------------------------------------------------------------------------------
    def network(self) -> Network:
        """The :class:`Network` this file describes (SI values, checked)."""
        with paused_gc():
            return self._network()

    def _network(self) -> Network:
        spec = self.spec
        net = Network(spec.name, spec.description)
        types = element_types()
        # nodes and elements given the same values (most of a big model) are converted and
        # checked once: (values as given) -> the first such node, or check_params' output
        alike: dict[tuple, Any] = {}
        for name, node in spec.nodes.items():
            key = None
            if node.prescribed is None:
                key = _alike(("node", node.fixed), (node.mass, node.x0, node.v0))
                first = alike.get(key)
                if first is not None:
                    net.add_like(name, first)
                    continue
            try:
                mass = (
                    0.0
                    if node.mass is None
                    else self.quantity(node.mass, "kg", "nodes", name, "mass")
                )
                x0 = None if node.x0 is None else self.quantity(node.x0, "m", "nodes", name, "x0")
                v0 = None if node.v0 is None else self.quantity(node.v0, "m/s", "nodes", name, "v0")
                if node.mass is not None and not 0 < mass < math.inf:
                    raise NetsimError(
                        f"mass must be > 0 kg and finite, got {mass:g} (omit mass for a "
                        "zero-mass node)",
                        self.where("nodes", name, "mass"),
                    )
                motion = self._prescribed(name, node) if node.prescribed else None
                net.node(name, mass=mass, fixed=node.fixed, x0=x0, v0=v0, prescribed=motion)
                if key is not None:
                    alike[key] = net.nodes[name]
            except KeyPathError as exc:  # a value that contradicts the node's motion
                raise NetsimError(exc.message, self.where("nodes", name, *exc.path)) from None
            except NetsimError as exc:
                if exc.where:
                    raise
                raise NetsimError(exc.message, self.where("nodes", name)) from None
        if not any(n.mass > 0 or n.prescribed is not None for n in net.nodes.values()):
            # a crash model is the motion of masses, or a component driven by a given motion
            # (a test at constant speed): without either there is nothing to report
            raise NetsimError(
                "the network has no mass and no driven node: give at least one node a mass "
                "(e.g. car: {mass: 873 kg, v0: 10 m/s}) or a prescribed motion",
                self.where("nodes"),
            )
        ports_of = {t: _getter([_port_field(p) for p in cls.ports]) for t, cls in types.items()}
        # a curve or a time function is a mapping: such elements are read one by one
        values_of = {
            t: _getter([p.name for p in cls.parameters])
            for t, cls in types.items()
            if all(p.kind not in ("curve", "function") for p in cls.parameters)
        }
        for name, el in spec.elements.items():
            cls = types[el.type]
            ports = ports_of[el.type](el)
            for port, node in zip(cls.ports, ports):
                if node not in spec.nodes:
                    close = difflib.get_close_matches(node, list(spec.nodes), n=1)
                    hint = f"did you mean '{close[0]}'? " if close else ""
                    raise NetsimError(
                        f"unknown node '{node}' ({hint}known: {', '.join(spec.nodes)})",
                        self.where("elements", name, port),
                    )
            values = values_of.get(el.type)
            key = None if values is None else _alike(el.type, values(el))
            checked = alike.get(key)
            if checked is not None:
                # the name is new among the elements and the ports are the type's, on known
                # nodes (above): a node's name or a node joined to itself is left to refuse
                if name in net.nodes or len(set(ports)) != len(ports):
                    try:
                        net.check_place(name, cls, ports)
                    except NetsimError as exc:
                        raise NetsimError(exc.message, self.where("elements", name)) from None
                net.add_checked(name, cls, ports, dict(checked))
                continue
            params: dict[str, Any] = {}
            for p in cls.parameters:
                raw = getattr(el, p.name)
                if p.kind == "curve":
                    form = curves.form_of(p)
                    params[p.name] = self.curve(raw, "elements", name, p.name, form=form)
                    continue
                if p.kind == "function":
                    params[p.name] = self.function(raw, p.unit, "elements", name, p.name)
                else:
                    params[p.name] = self.quantity(raw, p.unit, "elements", name, p.name)
                problem = p.check(params[p.name])
                if problem:
                    raise NetsimError(problem, self.where("elements", name, p.name))
            try:
                net.add(name, cls, *ports, **params)
            except NetsimError as exc:
                raise NetsimError(exc.message, self.where("elements", name)) from None
            if key is not None:
                alike[key] = net.elements[name].params
        try:
            check_links(net)
        except ReductionError as exc:  # a rigid link that cannot be contracted
            raise exc.located(self.where(*exc.key_path)) from None
        return net

    def run_settings(
        self,
        overrides: dict[str, Any] | None = None,
        net: Network | None = None,
        max_rows: int | None = None,
        check_size: bool = True,
    ) -> dict[str, Any]:
        """Keyword arguments of :func:`netsim.simulate` from the ``simulate`` section (SI),
        checked: 0 < dt <= t_end, a known method, finite tolerances.

        ``overrides``: values given on the command line (keys of the section, e.g.
        ``{"t_end": "300 ms"}``); their errors name the option (``--t-end``).  With ``net``
        (this model's network) the run itself is checked too: ``exact`` needs a linear
        network, and, unless ``check_size`` is False (a fit, which sets its own output times),
        the output may not exceed :data:`netsim.sizes.MAX_VALUES` values (or ``max_rows`` rows,
        when given).
        """
        given = dict(overrides or {})

        def where(key: str, *rest: Any) -> str:
            if key in given:
                return f"--{key.replace('_', '-')}"
            return self.where("simulate", key, *rest)

        s = self.spec.simulate
        if given:
            from pydantic import ValidationError

            from netsim.schema import SimulateSpec

            merged = {**s.model_dump(exclude_none=True), **given}
            try:
                s = SimulateSpec.model_validate(merged)
            except ValidationError as exc:
                path, message = _describe_error(exc.errors()[0], merged)
                raise NetsimError(message, where(*path)) from None
        t_end = self._quantity_at(s.t_end, "s", where("t_end"))
        if not (math.isfinite(t_end) and t_end > 0):
            raise NetsimError(f"t_end must be a positive time, got {t_end:g} s", where("t_end"))
        out: dict[str, Any] = {"t_end": t_end, "method": s.method, "rtol": s.rtol, "atol": s.atol}
        if s.dt is not None:
            dt = self._quantity_at(s.dt, "s", where("dt"))
            if not (math.isfinite(dt) and dt > 0):
                raise NetsimError(f"dt must be a positive time, got {dt:g} s", where("dt"))
            if dt > t_end:
                raise NetsimError(
                    f"dt = {dt:g} s is longer than t_end = {t_end:g} s, so the output would be "
                    "one row; choose dt <= t_end",
                    where("dt"),
                )
            out["dt"] = dt
        if s.max_crush is not None:
            out["max_crush_of"] = list(s.max_crush)
        if net is not None and s.method == "exact":
            self._check_exact(net, where("method"))
        if net is not None and check_size:
            from netsim import sizes

            if max_rows is not None and max_rows < 1:
                raise NetsimError(f"must be a number of rows >= 1, got {max_rows}", "--max-rows")
            size = sizes.estimate_output(
                net, t_end, out.get("dt"), solver_rows=self._exact_rows(net, s.method, out)
            )
            try:
                sizes.check_output(size, max_rows)
            except NetsimError as exc:
                # blame the value the user just changed on the command line, if any
                t_end_given = where("t_end").startswith("--")
                key = "dt" if "dt" in out and not t_end_given else "t_end"
                raise exc.located(where(key)) from None
        return out

    @staticmethod
    def _exact_rows(net: Network, method: str, settings: dict[str, Any]) -> int | None:
        """Rows of a run without dt on the exact path (its fixed output grid), else None."""
        if "dt" in settings or method not in ("auto", "exact"):
            return None
        from netsim.assemble import assemble
        from netsim.linear import MIN_STEPS, exact_problem
        from netsim.reduce import reduce
        from netsim.solve import AUTO_EXACT_LIMIT

        ode = reduce(assemble(net))
        fits = method == "exact" or ode.n_motion <= AUTO_EXACT_LIMIT
        if fits and exact_problem(ode) is None:
            return MIN_STEPS + 1  # netsim.solve._run_exact: linspace(0, t_end, MIN_STEPS + 1)
        return None

    @staticmethod
    def _check_exact(net: Network, where: str) -> None:
        from netsim.assemble import assemble
        from netsim.linear import exact_problem
        from netsim.reduce import reduce

        ode = reduce(assemble(net))
        if ode.linear and ode.nz == 0:
            why = exact_problem(ode)  # an input that is not a polynomial between breakpoints
            if why:
                raise NetsimError(why, where)
        else:
            nonlinear = [
                f"'{el.name}' ({el.type.type_name})"
                for el in net.elements.values()
                if el.type.linear is not True or el.type.n_states  # a property: per mode
            ]
            culprits = f": {', '.join(nonlinear[:3])}" if nonlinear else ""
            raise NetsimError(
                "method 'exact' needs a linear network without internal states, and this one is "
                f"not{culprits}; use auto, LSODA or Radau",
                where,
            )

    # -- writing -------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return self.spec.model_dump(by_alias=True, exclude_none=True, mode="json")

    def to_yaml(self, path: str | Path | None = None) -> str:
        """The model as YAML; loading it gives the same spec.

        ``path``: where the text will be written.  A relative ``file:`` of a curve starts at
        the model's folder; it is rewritten relative to ``path``'s folder (absolute where no
        relative path leads there), so the written model still finds its CSV.
        """
        data = self.to_dict()
        if path is not None:
            self._rebase_files(data, Path(os.path.abspath(path)).parent)
        return yaml.safe_dump(data, sort_keys=False, allow_unicode=True)

    def _rebase_files(self, data: dict[str, Any], folder: Path) -> None:
        types = element_types()
        for el in data.get("elements", {}).values():
            for p in types[el["type"]].parameters:
                value = el.get(p.name)
                if p.kind not in ("curve", "function") or not isinstance(value, dict):
                    continue
                key = "pulse" if "pulse" in value else "file"
                file = value.get(key)
                if not isinstance(file, str) or Path(os.path.expanduser(file)).is_absolute():
                    continue
                target = os.path.abspath(curves.resolve(file, self.folder))
                try:
                    value[key] = Path(os.path.relpath(target, folder)).as_posix()
                except ValueError:  # another drive (Windows): no relative path exists
                    value[key] = target

    def with_overrides(self, assignments: list[str]) -> Model:
        """A copy with ``NAME=VALUE`` assignments applied: a parameter name, or a dotted key
        path such as ``nodes.car.v0`` or ``simulate.t_end``."""
        data = self.to_dict()
        overridden = set(self.overridden)
        for item in assignments:
            name, sep, raw = item.partition("=")
            name = name.strip()
            if not sep or not name:
                raise NetsimError(f"--set '{item}': write NAME=VALUE, e.g. --set m='900 kg'")
            try:
                value = parse_yaml(raw, "--set")[0] if raw.strip() else raw
            except NetsimError as exc:
                raise NetsimError(f"--set '{item}': cannot read the value: {exc.message}") from None
            if name in data.get("parameters", {}):
                data["parameters"][name] = value
                overridden.add(("parameters", name))
                continue
            keys = name.split(".")
            target = data
            for key in keys[:-1]:
                if not isinstance(target, dict) or key not in target:
                    known = ", ".join(data.get("parameters", {})) or "none"
                    raise NetsimError(
                        f"--set '{item}': '{name}' is neither a parameter (known: {known}) nor "
                        "a key path of the model such as nodes.car.v0"
                    )
                target = target[key]
            if not isinstance(target, dict):
                raise NetsimError(f"--set '{item}': '{name}' is not a key path of the model")
            target[keys[-1]] = value
            overridden.add(tuple(keys))
        return from_dict(data, self.source, self.lines, frozenset(overridden))


def _getter(names: list[str]) -> Callable[[Any], tuple]:
    """A function of a spec instance: the tuple of its attributes ``names``."""
    if len(names) == 1:
        (only,) = names
        return lambda spec: (getattr(spec, only),)
    return operator.attrgetter(*names) if names else lambda spec: ()


def _alike(kind: Any, values: tuple) -> tuple:
    """The key of nodes or elements of ``kind`` given ``values`` (numbers, text, None): equal
    for equal values, and -0.0 apart from 0.0 (equal numbers, but not the same value)."""
    if 0.0 in values:
        return (kind, values, repr(values))  # repr(-0.0) is '-0.0'
    return (kind, values)


def _describe_error(err: dict[str, Any], data: dict[str, Any]) -> tuple[tuple, str]:
    """Turn one pydantic error into (key path, message with the fix)."""
    loc = list(err["loc"])
    kind = err["type"]
    # drop the discriminator tag pydantic inserts after elements.NAME
    if (
        len(loc) >= 3
        and loc[0] == "elements"
        and isinstance(loc[2], str)
        and loc[2] in element_types()
    ):
        el_type = loc.pop(2)
    else:
        el_type = None
    union_member = len(loc) >= 2 and loc[-1] in ("float", "str") and kind.endswith("_type")
    if union_member:  # a Quantity (number or text) given something else
        loc.pop()
    path = tuple(loc)
    field = str(loc[-1]) if loc else ""
    got = shorten(err.get("input"))
    if union_member and isinstance(err.get("input"), bool):
        return path, _no_bool_message(err["input"])
    if union_member:
        return path, (
            f"expected a number, a quantity such as '10 kg' or a parameter name, got {got}"
        )
    if kind == "value_error":
        return path, str(err["ctx"]["error"])
    if kind == "literal_error" and field == "method":
        lower = {m.lower(): m for m in METHODS}
        close = difflib.get_close_matches(str(err.get("input")).lower(), list(lower), n=1)
        hint = f"did you mean '{lower[close[0]]}'? " if close else ""
        return path, f"unknown method {got} ({hint}choose from {', '.join(METHODS)})"
    if kind == "bool_type":
        return path, f"expected true or false, got {got}"
    if kind == "union_tag_invalid":
        given = err.get("ctx", {}).get("tag", "?")
        close = difflib.get_close_matches(str(given), list(element_types()), n=1)
        hint = f"did you mean '{close[0]}'?" if close else f"known: {', '.join(element_types())}"
        return path + ("type",), f"unknown element type '{given}' ({hint})"
    if kind == "union_tag_not_found":
        return path, f"missing 'type' (one of: {', '.join(element_types())})"
    if el_type is not None:
        cls = element_types()[el_type]
        names = [p.name for p in cls.parameters]
        if kind == "missing":
            par = {p.name: p for p in cls.parameters}.get(field)
            what = f"parameter '{field}' ({par.description}, {par.unit})" if par else f"'{field}'"
            return path, f"missing {what} for a {el_type}"
        if kind == "extra_forbidden":
            close = difflib.get_close_matches(field, names + list(cls.ports), n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            return path, (
                f"unknown parameter '{field}' for a {el_type} ({hint}ports: "
                f"{', '.join(cls.ports)}; parameters: {', '.join(names)})"
            )
    if kind == "extra_forbidden":
        return path, f"unknown key '{field}' (see 'netsim schema' for the allowed keys)"
    if kind == "missing":
        return path, f"missing required key '{field}'"
    return path, f"{err['msg']} (got {got})"


def _validated(
    data: dict[str, Any], source: str, lines: Mapping[tuple, int] | None, overridden: frozenset
) -> BaseModel:
    """The spec of ``data`` by the pydantic models of :mod:`netsim.schema`, or the NetsimError
    of its first problem (``source:line key.path``)."""
    from pydantic import ValidationError

    from netsim.schema import model_spec_class

    elements = data.get("elements")
    used = (
        [el.get("type") for el in elements.values() if isinstance(el, dict)]
        if isinstance(elements, dict)
        else None
    )
    try:
        return model_spec_class(used).model_validate(data)
    except ValidationError as exc:
        # An unknown key is usually a misspelt required one: report it first, with the hint.
        errors = exc.errors()
        rank = {"union_tag_invalid": 0, "extra_forbidden": 1}
        err = min(errors, key=lambda e: rank.get(e["type"], 2))
        path, message = _describe_error(err, data)
        if err["type"] == "extra_forbidden":
            missing = [
                str(e["loc"][-1])
                for e in errors
                if e["type"] == "missing" and e["loc"][:-1] == err["loc"][:-1]
            ]
            close = difflib.get_close_matches(str(err["loc"][-1]), missing, n=1)
            if close:
                message += f"; did you mean '{close[0]}'?"
        model = Model(None, source, lines, overridden)  # type: ignore[arg-type]
        raise NetsimError(message, model.where(*path)) from None


def from_dict(
    data: Any,
    source: str = "<model>",
    lines: Mapping[tuple, int] | None = None,
    overridden: frozenset[tuple] = frozenset(),
) -> Model:
    """Validate a parsed model file; errors name ``source:line key.path`` (``--set key.path``
    for the ``overridden`` key paths)."""
    if not isinstance(data, dict):
        raise NetsimError(
            "a model file must be a mapping with name, nodes, elements, simulate", source
        )
    with paused_gc():  # an object per node and element: see netsim.bulk
        spec = plain_spec(data)  # the usual shape, without pydantic
        if spec is None:
            spec = _validated(data, source, lines, overridden)
    model = Model(spec, source, lines, overridden)
    _check_names(model)
    clash = sorted(set(spec.nodes) & set(spec.elements))
    if clash:
        raise NetsimError(
            f"'{clash[0]}' names both a node and an element; rename one",
            model.where("elements", clash[0]),
        )
    for name, value in spec.parameters.items():
        # every quantity string passes the grammar now, also one that no key uses (yet)
        if isinstance(value, str) and value.strip() not in spec.parameters:
            try:
                split_quantity(value)
            except NetsimError as exc:
                if not value.strip().isidentifier():
                    raise exc.located(model.where("parameters", name)) from None
    for i, target in enumerate(spec.simulate.max_crush or []):
        el = spec.elements.get(target)
        if target in spec.nodes or (el is not None and len(element_types()[el.type].ports) == 2):
            continue
        candidates = list(spec.nodes) + list(spec.elements)
        close = difflib.get_close_matches(target, candidates, n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise NetsimError(
            f"max_crush target '{target}' is not a node or a two-node element ({hint}nodes: "
            f"{', '.join(spec.nodes)})",
            model.where("simulate", "max_crush", i),
        )
    model.run_settings()  # t_end, dt and the rest of simulate: too, for every reader of the file
    return model


# Names become column prefixes (NODE.x, ELEMENT.f), comma-separated --y lists and --set key
# paths, so '.', ',', '=' and blanks cannot be part of them.
_NAME = re.compile(r"[^\W\d][\w-]*")


_NAMES = re.compile(r"(?:[^\W\d][\w-]*\n)*")  # names one a line: all of them at once


def _check_names(model: Model) -> None:
    spec = model.spec
    for section, names in (("nodes", spec.nodes), ("elements", spec.elements)):
        joined = "\n".join(names) + "\n"
        if joined.count("\n") == len(names) and _NAMES.fullmatch(joined):
            continue  # all good (no name holds a line break that would split it in two)
        for name in names:
            if not _NAME.fullmatch(name):
                raise NetsimError(
                    f"name {shorten(name)} is not allowed: a name starts with a letter or '_' "
                    "and has only letters, digits, '_' and '-' (no '.', which separates "
                    "NODE.x in the results)",
                    model.where(section, name),
                )
    for name in spec.parameters:
        if not name.isidentifier():
            raise NetsimError(
                f"parameter name {shorten(name)} is not allowed: use letters, digits and '_', "
                "starting with a letter or '_' (e.g. k_crush)",
                model.where("parameters", name),
            )


def load(path: str | Path) -> Model:
    """Read and validate a model file; every error is a one-line NetsimError with file:line."""
    p = Path(path)
    data, lines = parse_yaml(_read_text(p), str(p))
    return from_dict(data, str(p), lines)


def from_network(net: Network, t_end: float, dt: float | None = None) -> Model:
    """A model file (SI numbers) for a network built in Python."""
    types = {cls: name for name, cls in element_types().items()}
    nodes: dict[str, Any] = {}
    for n in net.nodes.values():
        d: dict[str, Any] = {}
        if n.mass:
            d["mass"] = n.mass
        if n.fixed:
            d["fixed"] = True
        if n.x0 is not None:
            d["x0"] = n.x0
        if n.v0 is not None:
            d["v0"] = n.v0
        nodes[n.name] = d
    elements: dict[str, Any] = {}
    for el in net.elements.values():
        d = {"type": types[el.type]}
        d.update(dict(zip(el.type.ports, el.nodes)))
        tables = {p.name: curves.form_of(p) for p in el.type.parameters if p.kind == "curve"}
        for k, v in el.params.items():
            if isinstance(v, timefunc.TimeFunction) and v.mapping is not None:
                d[k] = v.to_mapping()
                continue
            if callable(v):
                raise NetsimError(
                    f"element '{el.name}': a function of time cannot be written to YAML (only "
                    "a netsim.timefunc shape, table, file or pulse can)"
                )
            d[k] = curves.to_mapping(v, tables[k]) if k in tables else v
        elements[el.name] = d
    sim: dict[str, Any] = {"t_end": t_end}
    if dt is not None:
        sim["dt"] = dt
    return from_dict(
        {
            "name": net.name,
            "description": net.description,
            "nodes": nodes,
            "elements": elements,
            "simulate": sim,
        }
    )
