"""YAML that refuses a key given twice in one mapping (PyYAML keeps the last silently). ROS-free."""

from __future__ import annotations

from typing import Any

import yaml

__all__ = ["DuplicateKeyError", "load_mapping", "safe_load"]


class DuplicateKeyError(yaml.YAMLError):
    """A mapping with the same key twice; the message names the key and both lines."""


class _StrictLoader(yaml.SafeLoader):
    pass


def _mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            first = seen.get(key)
        except TypeError:  # an unhashable key: the stock constructor reports it
            break
        line = key_node.start_mark.line + 1
        if first is not None:
            raise DuplicateKeyError(f"line {line}: key {key!r} is given twice (first on line {first}); "
                                    f"keep one")
        seen[key] = line
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


def safe_load(text: str) -> Any:
    """``yaml.safe_load`` that raises ``DuplicateKeyError`` on a key given twice in a mapping."""
    return yaml.load(text, Loader=_StrictLoader)


def load_mapping(where: str, what: str, text: str | None = None) -> dict[Any, Any]:
    """The YAML mapping in the file ``where`` (or in ``text``, reported as ``where``); a
    ``CoreValueError`` names the file, ``what`` it should be, and why it cannot be read."""
    from pathlib import Path

    from swarm_common.validate import CoreValueError

    try:
        doc = safe_load(Path(where).read_text() if text is None else text)
    except OSError as exc:
        raise CoreValueError(f"{where}: cannot read the {what} ({exc.strerror})") from exc
    except yaml.YAMLError as exc:
        raise CoreValueError(f"{where}: not valid YAML: {exc}") from exc
    if not isinstance(doc, dict):
        raise CoreValueError(f"{where}: expected the {what}, a YAML mapping, got {type(doc).__name__}")
    return doc
