"""YAML configs validated by pydantic models, with errors that name the key, file and line.

Every config model derives from :class:`StrictModel` (unknown keys are errors). :func:`load_yaml_model`
reads a YAML file, keeps the line of each key, and turns a ``ValidationError`` into a
:class:`~toolkit.errors.ConfigError` such as::

    datasets/demo.yaml:7: splits.train.scenes: Input should be a valid integer (got 'two')
"""

from __future__ import annotations

import difflib
import hashlib
import json
import re
from pathlib import Path
from typing import Annotated, Any, TypeVar, get_args, get_origin

import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, ValidationError

from toolkit.errors import ConfigError

M = TypeVar("M", bound=BaseModel)

_SAFE = {  # names that become a file or folder name inside an output root
    False: re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}"),
    True: re.compile(r"[A-Za-z0-9][A-Za-z0-9 _.+()\-]{0,127}"),  # row labels such as "Safe expert (IL)"
}


def check_safe_name(value: str, what: str = "name", spaces: bool = False) -> str:
    """``value`` if it can name a file or folder inside an output root: no path separators, no leading '.',
    no '..', at most 128 characters; else ValueError saying what is allowed."""
    if not _SAFE[spaces].fullmatch(value) or ".." in value:
        allowed = "letters, digits, '_', '-', '.'" + (", spaces, '+', '(', ')'" if spaces else "")
        raise ValueError(
            f"{what} {value!r} is not a safe name: use {allowed}, starting with a letter or digit, no '..', at "
            "most 128 characters (it becomes a file or folder name)"
        )
    return value


def safe_name_from(label: str, limit: int = 128) -> str:
    """A safe name (:func:`check_safe_name`) for a free-form label such as a method's row name: every run of other
    characters becomes one '-', and a name longer than ``limit`` keeps its start and ends in 8 hex digits of the
    label's SHA-256, so two long labels that differ only at their ends stay apart."""
    name = re.sub(r"\.{2,}", ".", re.sub(r"[^A-Za-z0-9_.\-]+", "-", label)).strip("-.") or "unnamed"
    if not name[0].isalnum():
        name = "n" + name
    if len(name) > limit:
        digest = hashlib.sha256(label.encode()).hexdigest()[:8]
        name = f"{name[: limit - 9].rstrip('-.')}-{digest}"
    return name


SafeName = Annotated[str, AfterValidator(lambda v: check_safe_name(v))]
SafeLabel = Annotated[str, AfterValidator(lambda v: check_safe_name(v, "label", spaces=True))]


class StrictModel(BaseModel):
    """Base of every config model: unknown keys are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)


MAX_YAML_ALIASES = 16  # no shipped config uses one; a "billion laughs" file needs ~90


class _ConfigLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses what no config needs and what can hang or crash a loader: more than
    MAX_YAML_ALIASES aliases, an alias inside its own anchor (a recursive document) and duplicate keys
    (where plain YAML silently keeps the last)."""

    def __init__(self, stream):
        super().__init__(stream)
        self._aliases = 0
        self._open_anchors: set[str] = set()

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            self._aliases += 1
            if event.anchor in self._open_anchors:
                raise ConfigError(f"line {event.start_mark.line + 1}: the alias *{event.anchor} refers to itself")
            if self._aliases > MAX_YAML_ALIASES:
                raise ConfigError(
                    f"line {event.start_mark.line + 1}: more than {MAX_YAML_ALIASES} YAML aliases; "
                    "write the values out (configs need no aliases)"
                )
        return super().compose_node(parent, index)

    def _compose_anchored(self, compose, anchor):
        if anchor is not None:
            self._open_anchors.add(anchor)
        try:
            return compose(anchor)
        finally:
            self._open_anchors.discard(anchor)

    def compose_sequence_node(self, anchor):
        return self._compose_anchored(super().compose_sequence_node, anchor)

    def compose_mapping_node(self, anchor):
        node = self._compose_anchored(super().compose_mapping_node, anchor)
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else id(key_node)
            if key in seen:
                raise ConfigError(
                    f"line {key_node.start_mark.line + 1}: key '{key}' appears twice in the same mapping "
                    f"(first on line {seen[key]}); keep one"
                )
            seen[key] = key_node.start_mark.line + 1
        return node


def parse_yaml(text: str) -> tuple[Any, yaml.Node | None]:
    """(data, composed node) of a config's text with :class:`_ConfigLoader`; raises ConfigError."""
    loader = _ConfigLoader(text)
    try:
        node = loader.get_single_node()
        return (loader.construct_document(node) if node is not None else None), node
    finally:
        loader.dispose()


def _key_lines(node: yaml.Node, prefix: tuple = ()) -> dict[tuple, int]:
    """Map each key path (tuple of keys / indices) of a composed YAML document to its 1-based line."""
    lines: dict[tuple, int] = {}
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            path = (*prefix, key_node.value)
            lines[path] = key_node.start_mark.line + 1
            lines.update(_key_lines(value_node, path))
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            path = (*prefix, i)
            lines[path] = item.start_mark.line + 1
            lines.update(_key_lines(item, path))
    return lines


def _model_in(annotation: Any) -> Any:
    """The pydantic model inside an annotation such as ``Model | None`` (or the annotation itself)."""
    for a in (annotation, *get_args(annotation)):
        if isinstance(a, type) and issubclass(a, BaseModel):
            return a
    return annotation


def _allowed_keys(model: type[BaseModel], loc: tuple) -> list[str]:
    """The field names valid at ``loc`` (the parent of an unknown key), for a did-you-mean hint."""
    current: Any = model
    for part in loc:
        if get_origin(current) is dict:  # a mapping: ``part`` is one of its keys
            current = _model_in(get_args(current)[1])
            continue
        fields = getattr(current, "model_fields", None)
        if fields is None or part not in fields:
            return []
        annotation = fields[part].annotation
        current = annotation if get_origin(annotation) is dict else _model_in(annotation)
    return list(getattr(current, "model_fields", {}).keys())


def format_validation_error(
    err: ValidationError,
    model: type[BaseModel],
    source: str,
    lines: dict[tuple, int],
    overrides: dict[str, Any] | None = None,
) -> str:
    """Render a pydantic error as ``file:line: dotted.key: message`` lines; an error in a value that came
    from ``--set`` (``overrides``, dotted keys) names that ``--set`` instead of the file."""
    out = []
    set_at = {tuple(k.split(".")): f"--set {k}={v}" for k, v in (overrides or {}).items()}
    for e in err.errors():
        loc = tuple(e["loc"])
        dotted = ".".join(str(p) for p in loc) or "<root>"
        key = tuple(str(p) for p in loc)
        from_set = next((v for k, v in set_at.items() if k[: len(key)] == key or key[: len(k)] == k), None)
        line = next((lines[loc[:i]] for i in range(len(loc), 0, -1) if loc[:i] in lines), None)
        where = from_set if from_set else f"{source}:{line}" if line else source
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            allowed = _allowed_keys(model, loc[:-1])
            close = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
            msg = f"unknown key '{loc[-1]}'" + (f" (did you mean '{close[0]}'?)" if close else "")
            if allowed:
                msg += f"; valid keys here: {', '.join(allowed)}"
        elif "input" in e and not isinstance(e["input"], dict | list):
            msg += f" (got {e['input']!r})"
        out.append(f"{where}: {dotted}: {msg}")
    return "\n".join(out)


def load_yaml_model(path: str | Path, model: type[M], overrides: dict[str, Any] | None = None) -> M:
    """Load ``path`` and validate it as ``model``; raise :class:`ConfigError` naming file, line and key."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(
            f"config file not found: {path} (check the path; shipped configs live in datasets/, "
            "policies/ and evaluation/)"
        )
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason}); save the config as UTF-8"
        ) from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    try:
        data, node = parse_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of keys, got {type(data).__name__}")
    for dotted, value in (overrides or {}).items():
        _set_dotted(data, dotted, value)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        lines = _key_lines(node) if node is not None else {}
        raise ConfigError(format_validation_error(exc, model, str(path), lines, overrides)) from None


def validate_model(data: dict[str, Any], model: type[M], source: str = "<config>") -> M:
    """Validate an in-memory mapping as ``model`` with the same error format as files."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, model, source, {})) from None


def overridden_model(base: dict[str, Any], overrides: list[str], model: type[M], source: str = "--set") -> M:
    """``model`` validated from ``base`` with command-line ``key.sub=value`` overrides applied on top."""
    data = json.loads(json.dumps(base))
    for text in overrides:
        _set_dotted(data, *parse_override(text))
    return validate_model(data, model, source)


def _set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``a.b.0.c`` in nested mappings and lists (a number indexes a list)."""
    keys = dotted.split(".")
    node: Any = data
    for i, k in enumerate(keys):
        last = i == len(keys) - 1
        if isinstance(node, list):
            if not k.isdigit() or int(k) >= len(node):
                where = ".".join(keys[:i]) or "the config"
                raise ConfigError(
                    f"override '{dotted}': {where} is a list of {len(node)}; use an index 0-{len(node) - 1}"
                )
            k = int(k)
        elif not isinstance(node, dict):
            raise ConfigError(f"override '{dotted}': {'.'.join(keys[:i])} is a value, not a section")
        if last:
            node[k] = value
        else:
            node = node[k] if isinstance(node, list) or k in node else node.setdefault(k, {})


def parse_override(text: str) -> tuple[str, Any]:
    """Parse a command-line override ``a.b=value`` (the value is read as YAML: numbers, lists, ...)."""
    if "=" not in text:
        raise ConfigError(f"override '{text}' must look like key.sub=value")
    key, value = text.split("=", 1)
    try:
        return key.strip(), yaml.safe_load(value)
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set {text}: the value is not valid YAML ({exc}); quote it or fix it") from None
