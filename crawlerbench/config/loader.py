"""Loading profiles and scenarios from YAML: built-in names or paths, strict validation, one-line errors.

A YAML file is untrusted input. It is read once (the hash in the record is of the bytes parsed), at most
``MAX_FILE_BYTES``, from a regular file only, as UTF-8. PyYAML's safe loader composes it with bounds: at
most ``MAX_DEPTH`` levels of nesting and ``MAX_ALIASES`` aliases, at most ``MAX_NODES`` values once
aliases are expanded (an alias bomb is refused after that much work, not after a gigabyte), no
recursive alias, and no key twice in one mapping (both lines are named). Every refusal is one line
``FILE: where: expected ..., found ...``.
"""

from __future__ import annotations

import hashlib
import os
import stat
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Generic, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from ..errors import InputError
from .errors import ConfigError
from .messages import describe, format_validation_error, one_line
from .profile import Profile
from .scenario import Scenario

M = TypeVar("M", bound=BaseModel)
T = TypeVar("T")

DEFAULT_PROFILE = "lab-crawler"
MAX_FILE_BYTES = 1 << 20  # 1 MiB: the largest built-in is under 10 kB
MAX_DEPTH = 32  # levels of nesting (the schemas need 5)
MAX_ALIASES = 1000
MAX_NODES = 100_000  # scalars, lists and mappings after aliases are expanded
MERGE_TAG = "tag:yaml.org,2002:merge"

__all__ = ["DEFAULT_PROFILE", "Loaded", "describe", "format_validation_error"]


@dataclass(frozen=True)
class Loaded(Generic[T]):
    """A validated document with where it came from and a content hash for the trial record."""

    doc: T
    path: str
    sha256: str


class YamlLimit(InputError):
    """A bound of the hardened loader was hit: ``where`` (line/column or a key path), expected, found."""

    def __init__(self, where: str, expected: str, found: str):
        super().__init__(f"{where}: expected {expected}, found {found}")
        self.where, self.expected, self.found = where, expected, found


def _at(mark: yaml.Mark | None) -> str:
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "(unknown position)"


class BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe loader whose composer counts nesting depth and aliases while it builds the node tree."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0

    def compose_node(self, parent: yaml.Node | None, index: object) -> yaml.Node:  # type: ignore[override]
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise YamlLimit(_at(mark), f"nesting at most {MAX_DEPTH} levels deep", "deeper nesting")
            if self.check_event(yaml.AliasEvent):
                self._aliases += 1
                if self._aliases > MAX_ALIASES:
                    mark = self.peek_event().start_mark
                    raise YamlLimit(_at(mark), f"at most {MAX_ALIASES} aliases", "more")
            return super().compose_node(parent, index)  # type: ignore[misc]
        finally:
            self._depth -= 1


class _Walk:
    """One pass over the composed node graph as the constructor will expand it: counts values, follows
    aliases, refuses recursion and duplicate keys. Stops after MAX_NODES, so its cost is bounded."""

    def __init__(self) -> None:
        self.count = 0
        self.on_path: set[int] = set()

    def visit(self, node: yaml.Node, path: str, depth: int) -> None:
        self.count += 1
        if self.count > MAX_NODES:
            raise YamlLimit(path or "(top level)", f"at most {MAX_NODES} values once aliases are expanded",
                            "more (an alias bomb?)")
        if depth > MAX_DEPTH:
            raise YamlLimit(path, f"nesting at most {MAX_DEPTH} levels deep (aliases expanded)", "deeper nesting")
        if isinstance(node, yaml.ScalarNode):
            return
        if id(node) in self.on_path:
            raise YamlLimit(f"{path} ({_at(node.start_mark)})", "no alias inside its own anchor", "a recursive alias")
        self.on_path.add(id(node))
        if isinstance(node, yaml.SequenceNode):
            for i, child in enumerate(node.value):
                self.visit(child, f"{path}.{i}" if path else str(i), depth + 1)
        elif isinstance(node, yaml.MappingNode):
            self._mapping(node, path, depth)
        self.on_path.discard(id(node))

    def _mapping(self, node: yaml.MappingNode, path: str, depth: int) -> None:
        first_line: dict[tuple[str, str], int] = {}
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode) and key.tag != MERGE_TAG:
                name = f"{path}.{key.value}" if path else str(key.value)
                line = key.start_mark.line + 1
                if (key.tag, key.value) in first_line:
                    raise YamlLimit(one_line(name), "each key once in a mapping",
                                    f"it twice, at lines {first_line[(key.tag, key.value)]} and {line}")
                first_line[(key.tag, key.value)] = line
            else:
                name = path
                self.visit(key, path, depth + 1)
            self.visit(value, name, depth + 1)


def _read_bytes(path: Path) -> bytes:
    """A regular file of at most MAX_FILE_BYTES; a directory or device is named as such."""
    try:
        st = path.stat()
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read: {exc.strerror}: expected a readable YAML file"]) from None
    if stat.S_ISDIR(st.st_mode):
        raise ConfigError([f"{path}: is a directory: expected a YAML file, found a directory"])
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError([f"{path}: is not a regular file: expected a YAML file, found a device, FIFO or socket"])
    if st.st_size > MAX_FILE_BYTES:
        raise ConfigError([f"{path}: (file): expected at most {MAX_FILE_BYTES} bytes, found {st.st_size} bytes"])
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read: {exc.strerror}: expected a readable YAML file"]) from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError([f"{path}: (file): expected at most {MAX_FILE_BYTES} bytes, found more"])
    return data


def _decode(path: Path, data: bytes) -> str:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError([f"{path}: byte {exc.start}: expected UTF-8 text, found byte "
                           f"0x{data[exc.start]:02x}"]) from None
    return text.removeprefix("\ufeff")


def _yaml_problem(path: Path, text: str, exc: yaml.YAMLError) -> str:
    if isinstance(exc, yaml.reader.ReaderError):
        line = text.count("\n", 0, exc.position) + 1
        return (f"{path}: line {line}: expected printable YAML text, found the character "
                f"{describe(exc.character)}")
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    return one_line(f"{path}: {_at(mark)}: expected valid YAML, found a YAML syntax error: {problem}")


def load_yaml_text(text: str) -> Any:
    """One YAML document composed within the loader's bounds, walked, then constructed (YamlLimit,
    yaml.YAMLError); None for an empty document."""
    loader = BoundedLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _Walk().visit(node, "", 0)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def parse_bytes(path: Path, data: bytes) -> dict:
    """Bytes of a YAML file → its top-level mapping, or ConfigError with one line per problem."""
    text = _decode(path, data)
    try:
        doc = load_yaml_text(text)
    except YamlLimit as exc:
        raise ConfigError([one_line(f"{path}: {exc}")]) from None
    except yaml.YAMLError as exc:
        raise ConfigError([_yaml_problem(path, text, exc)]) from None
    except (ValueError, OverflowError, RecursionError) as exc:  # e.g. an integer of more than 4300 digits
        raise ConfigError([one_line(f"{path}: (a value): expected a YAML value Python can hold, found {exc}")]) \
            from None
    if doc is None:
        raise ConfigError([f"{path}: (top level): expected a YAML mapping, found an empty file"])
    if not isinstance(doc, dict):
        raise ConfigError([f"{path}: (top level): expected a YAML mapping, found {type(doc).__name__}"])
    return doc


def parse_yaml(path: Path) -> dict:
    return parse_bytes(path, _read_bytes(path))


def builtin_dir(kind: str) -> Path:
    return Path(str(resources.files("crawlerbench") / kind))


def builtin_names(kind: str) -> list[str]:
    return sorted(p.stem for p in builtin_dir(kind).glob("*.yaml"))


def _not_a_file(raw: str | Path, p: Path) -> ConfigError:
    if p.is_dir():
        return ConfigError([f"{raw}: is a directory: expected a YAML file, found a directory"])
    return ConfigError([f"{raw}: is not a regular file: expected a YAML file, found a device, FIFO or socket"])


def resolve(name_or_path: str | Path, kind: str) -> Path:
    """A path to an existing file, or the name of a built-in ``profiles``/``scenarios`` entry."""
    p = Path(name_or_path).expanduser()
    if p.is_file():
        return p
    looks_like_path = p.suffix in (".yaml", ".yml") or "/" in str(name_or_path)
    if not looks_like_path:
        candidate = builtin_dir(kind) / f"{p.name}.yaml"
        if candidate.is_file():
            return candidate
        if p.exists():
            raise _not_a_file(name_or_path, p)
        raise ConfigError(
            [f"{name_or_path}: no such {kind[:-1]}: expected a file path or one of "
             f"{', '.join(builtin_names(kind))}"]
        )
    if p.exists():
        raise _not_a_file(name_or_path, p)
    raise ConfigError([f"{name_or_path}: file not found: expected an existing YAML file"])


def validate_data(file: str, data: dict, model: type[M]) -> M:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(file, exc)) from None


def load_model(path: Path, model: type[M] | None = None) -> Loaded[M]:
    """Read once, parse, validate; ``model`` None: a profile if it has ``crawler:``, else a scenario."""
    raw = _read_bytes(path)
    data = parse_bytes(path, raw)
    kind = model or detect_kind_of(data)
    doc = validate_data(str(path), data, kind)
    return Loaded(doc=doc, path=str(path), sha256=hashlib.sha256(raw).hexdigest())  # type: ignore[arg-type]


def load_profile(name_or_path: str | Path | None = None) -> Loaded[Profile]:
    return load_model(resolve(name_or_path or DEFAULT_PROFILE, "profiles"), Profile)


def load_scenario(name_or_path: str | Path) -> Loaded[Scenario]:
    return load_model(resolve(name_or_path, "scenarios"), Scenario)


def detect_kind_of(data: dict) -> type[BaseModel]:
    """Profiles carry ``crawler:``; everything else is checked as a scenario."""
    return Profile if "crawler" in data or "drivetrains" in data else Scenario


def detect_kind(path: Path) -> type[BaseModel]:
    return detect_kind_of(parse_yaml(path))


def resolve_any(raw: str) -> Path:
    """A path, or a built-in name: scenarios first, then profiles."""
    p = Path(raw)
    if p.is_file():
        return p
    for kind in ("scenarios", "profiles"):
        if (builtin_dir(kind) / f"{raw}.yaml").is_file() and "/" not in raw:
            return builtin_dir(kind) / f"{raw}.yaml"
    return resolve(raw, "scenarios")


def load_any(raw: str) -> Loaded[Any]:
    return load_model(resolve_any(raw))


def check_files(paths: list[str]) -> list[str]:
    """Validate each file (by name or path); return every problem found, empty when all are valid."""
    problems: list[str] = []
    for raw in paths:
        try:
            load_any(raw)
        except ConfigError as exc:
            problems.extend(exc.problems)
    return problems
