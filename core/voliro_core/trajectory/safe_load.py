"""Bounded JSON and YAML loading for trajectory documents (hostile uploads included).

Two hazards of the stock loaders are closed here, before any trajectory code sees the data
(`short_repr` and `listing` then keep error messages short whatever the value):

- **YAML alias expansion.** An alias (``*a``) re-uses the anchored node, so a 1.4 KB "billion
  laughs" document composes cheaply but stands for ~10^12 nodes; anything that walks it
  (checking, ``repr`` in an error message) then holds the GIL for minutes. `BoundedYamlLoader`
  counts every node *as expanded* (an alias costs the size of the subtree it names) and
  refuses the document once the count passes its budget: one node per byte of the document,
  at least `YAML_MIN_NODE_BUDGET`. A trajectory written out without aliases stays far below
  it (a keyframe is some 16 nodes in 50 or more bytes), so anchors for repeated values stay
  usable (the reason for counting rather than refusing aliases outright), and the work of
  everything downstream stays linear in the upload's size. Scanning and parsing run in
  libyaml when PyYAML has it (about 5x faster; one short C call per event), composing in
  Python, where the budget is counted.
- **Numbers no float64 can hold.** A 4,000-digit integer is a Python int that ``float()``
  refuses (OverflowError), and past 4,300 digits ``int()`` itself raises ValueError. Integer
  literals longer than `MAX_INT_LITERAL_CHARS` become `OutOfRangeNumber` without being
  converted (a sexagesimal or binary YAML literal of megabytes would otherwise cost quadratic
  big-int work), and `read_number` turns any value into a float or a sentence saying why not.
"""

from __future__ import annotations

import json
import math
import re
import reprlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import Resolver
from yaml.scanner import Scanner

YAML_MIN_NODE_BUDGET = 10_000
# float64 tops out near 1.8e308 (309 digits); a longer literal is out of range in any base
# that a trajectory would use, and a bound keeps int() off quadratic big-number work.
MAX_INT_LITERAL_CHARS = 400
NAMES_LISTED = 10  # names shown by `listing` (unknown keys, columns), then "and N more"

_REPR = reprlib.Repr()
_REPR.maxlevel = 2
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 4
_REPR.maxstring = _REPR.maxother = 40


def short_repr(val: Any) -> str:
    """A repr of bounded size and bounded work (nested and huge values included)."""
    try:
        r = _REPR.repr(val)
    except ValueError:  # an int past Python's str-digits limit
        r = f"<{type(val).__name__}>"
    return r if len(r) <= 60 else r[:57] + "..."


def listing(what: str, names: Sequence[Any], render: Callable[[Any], str] = short_repr) -> str:
    """``"unknown keys: 'a', 'b' ... and 12 more"``: at most a few names, each shortened."""
    shown = ", ".join(render(n) for n in names[:NAMES_LISTED])
    more = f" ... and {len(names) - NAMES_LISTED} more" if len(names) > NAMES_LISTED else ""
    return f"{what}: {shown}{more}"


class OutOfRangeNumber:
    """A number literal too long to be a float64 (kept unconverted, reported by its size)."""

    def __init__(self, literal: str) -> None:
        self.chars = len(literal)

    def __repr__(self) -> str:
        return f"<a {self.chars}-character number>"


@dataclass(frozen=True)
class NumberProblem:
    """Why a value is not a usable number; ``limit`` is "finite" for out-of-range numbers."""

    why: str
    limit: str | None = None


def read_number(val: Any) -> float | NumberProblem:
    """The value as a finite float, or the problem with it (never raises)."""
    if isinstance(val, OutOfRangeNumber):
        return NumberProblem(
            f"a {val.chars}-character number is beyond the float64 range (~1.8e308)", "finite"
        )
    if isinstance(val, bool) or not isinstance(val, int | float):
        return NumberProblem(f"expected a number, got {short_repr(val)}")
    try:
        x = float(val)
    except OverflowError:  # only an int overflows float()
        assert isinstance(val, int)
        return NumberProblem(
            f"an integer of {val.bit_length()} bits is beyond the float64 range", "finite"
        )
    if not math.isfinite(x):
        return NumberProblem(f"{x} is not finite", "finite")
    return x


# ---------------------------------------------------------------------------- JSON
def _json_int(literal: str) -> int | OutOfRangeNumber:
    digits = literal.lstrip("-")
    return OutOfRangeNumber(literal) if len(digits) > MAX_INT_LITERAL_CHARS else int(literal)


def load_json(text: str) -> Any:
    """``json.loads`` with integers past `MAX_INT_LITERAL_CHARS` digits kept unconverted
    (NaN/Infinity literals load as floats; `read_number` refuses them)."""
    return json.loads(text, parse_int=_json_int)


# ---------------------------------------------------------------------------- YAML
class YamlBudgetError(yaml.composer.ComposerError):
    """The document expands (through aliases) to more nodes than its budget."""


class _BoundedLoading(Composer, SafeConstructor, Resolver):
    """The composer with the expanded-node budget, the safe constructor with safe integers and
    the resolver; the event source (libyaml's or PyYAML's parser) is mixed in below.

    It also reads exponent floats without a dot (1e-3, 2E5) as numbers, as YAML 1.2 and JSON
    do; PyYAML's YAML 1.1 rules would make them strings.
    """

    def __init__(self, stream: str) -> None:
        Composer.__init__(self)
        SafeConstructor.__init__(self)
        Resolver.__init__(self)
        self.node_budget = max(YAML_MIN_NODE_BUDGET, len(stream))
        self._expanded = 0  # nodes composed so far, each alias counted as its subtree
        self._subtree: dict[int, int] = {}  # id(node) -> expanded size of its subtree

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        mark = self.peek_event().start_mark  # type: ignore[attr-defined]
        if self.check_event(yaml.AliasEvent):  # type: ignore[attr-defined]
            node = super().compose_node(parent, index)
            # an alias to a node still being composed (a recursive structure) counts once
            self._spend(self._subtree.get(id(node), 1), mark)
            return node
        before = self._expanded
        node = super().compose_node(parent, index)
        self._spend(1, mark)
        self._subtree[id(node)] = self._expanded - before
        return node

    def _spend(self, nodes: int, mark: yaml.Mark) -> None:
        self._expanded += nodes
        if self._expanded > self.node_budget:
            raise YamlBudgetError(
                None,
                None,
                f"the document expands to more than {self.node_budget} nodes through "
                "aliases (*name); write the values out or use fewer aliases",
                mark,
            )

    def construct_yaml_int(self, node: yaml.ScalarNode) -> Any:
        literal = str(self.construct_scalar(node))
        if len(literal) > MAX_INT_LITERAL_CHARS:
            return OutOfRangeNumber(literal)
        return super().construct_yaml_int(node)


# (the stubs bound a constructor's loader type to PyYAML's own loader classes)
_BoundedLoading.add_constructor(  # type: ignore[type-var]
    "tag:yaml.org,2002:int", _BoundedLoading.construct_yaml_int
)
_BoundedLoading.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


class PyBoundedYamlLoader(_BoundedLoading, Reader, Scanner, Parser):
    """The bounded loader on PyYAML's pure-Python scanner and parser."""

    def __init__(self, stream: str) -> None:
        Reader.__init__(self, stream)
        Scanner.__init__(self)
        Parser.__init__(self)
        _BoundedLoading.__init__(self, stream)


if yaml.__with_libyaml__:
    from yaml._yaml import CParser

    class CBoundedYamlLoader(_BoundedLoading, CParser):
        """The bounded loader on libyaml's scanner and parser."""

        def __init__(self, stream: str) -> None:
            CParser.__init__(self, stream)
            _BoundedLoading.__init__(self, stream)

    BOUNDED_LOADERS: tuple[type[_BoundedLoading], ...] = (CBoundedYamlLoader, PyBoundedYamlLoader)
else:  # pragma: no cover - PyYAML built without libyaml
    BOUNDED_LOADERS = (PyBoundedYamlLoader,)
BoundedYamlLoader = BOUNDED_LOADERS[0]  # the fastest one available


def load_yaml(text: str, loader: type[_BoundedLoading] = BoundedYamlLoader) -> Any:
    """One YAML document through a bounded loader; raises yaml.YAMLError (a
    `YamlBudgetError` for an alias bomb) with the position of the problem."""
    instance = loader(text)
    try:
        return instance.get_single_data()
    finally:
        instance.dispose()  # type: ignore[attr-defined]  # the parser's
