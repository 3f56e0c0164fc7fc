"""Reading YAML input safely: bounded size, nesting and alias expansion; duplicate keys refused.

``yaml.safe_load`` builds no objects, but it still accepts a few hundred bytes that expand to a billion nodes
through aliases ("billion laughs"), nesting deep enough to overflow Python's stack, and a key given twice
(the later value silently wins). Problem and vehicle files are small, so the limits below are far above
any real file and far below any harm.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from hhv_nlp.schema import ProblemError

MAX_FILE_BYTES = 1_000_000
MAX_DEPTH = 32  # nested mappings/lists
MAX_ALIASES = 100  # uses of an anchor (*name)
MAX_NODES = 100_000  # scalars, lists and mappings after alias expansion


class _LimitError(Exception):
    pass


class _BoundedLoader(yaml.SafeLoader):
    """SafeLoader that counts depth and aliases while composing and refuses duplicate keys."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                mark = self.peek_event().start_mark
                raise _LimitError(f"more than {MAX_ALIASES} aliases (line {mark.line + 1})")
        self._depth += 1
        if self._depth > MAX_DEPTH:
            mark = self.peek_event().start_mark
            raise _LimitError(f"nesting deeper than {MAX_DEPTH} levels (line {mark.line + 1})")
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, Any] = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    hashable = key in seen
                except TypeError:
                    continue  # unhashable keys are reported by the base class
                if hashable:
                    raise _LimitError(f"key {str(key)[:40]!r} appears twice (lines {seen[key] + 1} and "
                                      f"{key_node.start_mark.line + 1})")
                seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)


def _count_nodes(node: yaml.Node, budget: list[int], memo: dict[int, int]) -> int:
    """Nodes under ``node`` with aliases expanded; stops (raises) once the budget is spent."""
    key = id(node)
    if key in memo:
        n = memo[key]
        budget[0] -= n
        if budget[0] < 0:
            raise _LimitError(f"the aliases expand to more than {MAX_NODES} values")
        return n
    n = 1
    budget[0] -= 1
    if budget[0] < 0:
        raise _LimitError(f"the aliases expand to more than {MAX_NODES} values")
    if isinstance(node, yaml.SequenceNode):
        for child in node.value:
            n += _count_nodes(child, budget, memo)
    elif isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            n += _count_nodes(k, budget, memo) + _count_nodes(v, budget, memo)
    memo[key] = n
    return n


def read_yaml(path: Path) -> tuple[Any, str]:
    """Load one YAML document from ``path``; returns (data, text). Raises :class:`ProblemError` with one line."""
    path = Path(path)
    if path.is_dir():
        raise ProblemError(f"{path}: is a folder, expected a YAML file")
    if not path.is_file():
        raise ProblemError(f"{path}: file not found")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ProblemError(f"{path}: {size} bytes; a problem or vehicle file is at most {MAX_FILE_BYTES} bytes")
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ProblemError(f"{path}: cannot be read ({exc})") from None
    loader = _BoundedLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None, text
        _count_nodes(node, [MAX_NODES], {})
        return loader.construct_document(node), text
    except _LimitError as exc:
        raise ProblemError(f"{path}: not accepted as input: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        loc = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ProblemError(f"{path}: not valid YAML{loc}: {problem}") from None
    except RecursionError:
        raise ProblemError(f"{path}: not accepted as input: nesting too deep") from None
    finally:
        loader.dispose()
