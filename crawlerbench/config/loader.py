"""Loading profiles and scenarios from YAML: built-in names or paths, strict validation, one-line errors."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Generic, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from .errors import ConfigError
from .profile import Profile
from .scenario import Scenario

M = TypeVar("M", bound=BaseModel)
T = TypeVar("T")

DEFAULT_PROFILE = "lab-crawler"


@dataclass(frozen=True)
class Loaded(Generic[T]):
    """A validated document with where it came from and a content hash for the trial record."""

    doc: T
    path: str
    sha256: str


def builtin_dir(kind: str) -> Path:
    return Path(str(resources.files("crawlerbench") / kind))


def builtin_names(kind: str) -> list[str]:
    return sorted(p.stem for p in builtin_dir(kind).glob("*.yaml"))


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
        raise ConfigError(
            [f"{name_or_path}: no such {kind[:-1]}: expected a file path or one of "
             f"{', '.join(builtin_names(kind))}"]
        )
    raise ConfigError([f"{name_or_path}: file not found"])


def _describe(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def format_validation_error(file: str, err: ValidationError) -> list[str]:
    problems: list[str] = []
    for e in err.errors():
        loc = ".".join(str(x) for x in e["loc"] if not str(x).startswith("function-after"))
        loc = loc or "(top level)"
        kind = e["type"]
        if kind == "extra_forbidden":
            msg = "unknown key (a typo?): expected only the documented keys, found this one"
        elif kind == "missing":
            msg = "missing: expected this required field, found nothing"
        else:
            text = e["msg"]
            for prefix in ("Value error, ", "Input should be ", "Assertion failed, "):
                if text.startswith(prefix):
                    text = text[len(prefix):]
            # a validator that names what it found itself: don't append the whole input object
            msg = f"expected {text}" if ", found " in text else f"expected {text}, found {_describe(e.get('input'))}"
        problems.append(f"{file}: {loc}: {msg}")
    return problems


def parse_yaml(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read: {exc.strerror}"]) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "(unknown position)"
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError([f"{path}: {where}: YAML syntax error: {problem}"]) from None
    if data is None:
        raise ConfigError([f"{path}: (top level): expected a YAML mapping, found an empty file"])
    if not isinstance(data, dict):
        raise ConfigError([f"{path}: (top level): expected a YAML mapping, found {type(data).__name__}"])
    return data


def load_model(path: Path, model: type[M]) -> Loaded[M]:
    data = parse_yaml(path)
    try:
        doc = model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(str(path), exc)) from None
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return Loaded(doc=doc, path=str(path), sha256=digest)


def load_profile(name_or_path: str | Path | None = None) -> Loaded[Profile]:
    return load_model(resolve(name_or_path or DEFAULT_PROFILE, "profiles"), Profile)


def load_scenario(name_or_path: str | Path) -> Loaded[Scenario]:
    return load_model(resolve(name_or_path, "scenarios"), Scenario)


def detect_kind(path: Path) -> type[BaseModel]:
    """Profiles carry ``crawler:``; everything else is checked as a scenario."""
    data = parse_yaml(path)
    return Profile if "crawler" in data or "drivetrains" in data else Scenario


def check_files(paths: list[str]) -> list[str]:
    """Validate each file (by name or path); return every problem found, empty when all are valid."""
    problems: list[str] = []
    for raw in paths:
        try:
            p = Path(raw)
            if not p.is_file():
                # a built-in name: try scenarios first, then profiles
                for kind in ("scenarios", "profiles"):
                    if (builtin_dir(kind) / f"{raw}.yaml").is_file():
                        p = builtin_dir(kind) / f"{raw}.yaml"
                        break
                else:
                    p = resolve(raw, "scenarios")
            load_model(p, detect_kind(p))
        except ConfigError as exc:
            problems.extend(exc.problems)
    return problems
