"""Static checks of the deployment files (docker-compose.yml, docker/*.Dockerfile, .dockerignore).

No Docker engine runs where the tests run, so this module reads the files the way Docker and
Compose would (Compose interpolation, Dockerfile instructions, .dockerignore patterns) and
returns lists of problems; the tests assert the lists are empty, and feed broken inputs to show
that each check can fail.
"""

from __future__ import annotations

import fnmatch
import json
import re
import shlex
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsonschema
import yaml

REPO = Path(__file__).resolve().parents[2]
COMPOSE_FILE = REPO / "docker-compose.yml"
COMPOSE_SCHEMA = Path(__file__).resolve().parent / "compose-spec.json"
DOCKERIGNORE = REPO / ".dockerignore"
LOOPBACK = "127.0.0.1"

# ${NAME}, ${NAME:-default}, ${NAME-default}, ${NAME:?err}, ${NAME?err}, ${NAME:+alt}, ${NAME+alt}
_INTERPOLATION = re.compile(
    r"\$\{(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?:(?P<op>:?[-?+])(?P<arg>[^}]*))?\}"
)
_BARE_VARIABLE = re.compile(r"\$(?P<name>[A-Za-z_][A-Za-z0-9_]*)")


# ----------------------------------------------------------------------------- compose
def load_compose(path: Path = COMPOSE_FILE) -> dict[str, Any]:
    with path.open(encoding="utf-8") as f:
        doc = yaml.safe_load(f)
    if not isinstance(doc, dict):
        raise ValueError(f"{path} is not a YAML mapping")
    return doc


def schema_errors(doc: Any) -> list[str]:
    """Violations of the Compose Specification's JSON schema, each with its path in the file."""
    schema = json.loads(COMPOSE_SCHEMA.read_text(encoding="utf-8"))
    validator = jsonschema.Draft7Validator(schema)
    return [
        f"{'/'.join(str(p) for p in error.absolute_path) or '<root>'}: {error.message}"
        for error in sorted(validator.iter_errors(doc), key=lambda e: list(e.absolute_path))
    ]


def interpolate(value: str, env: Mapping[str, str]) -> str:
    """Compose's variable interpolation of one string ($$ is a literal $)."""

    def replace(match: re.Match[str]) -> str:
        name, op, arg = match["name"], match["op"], match["arg"] or ""
        is_set = name in env
        is_nonempty = bool(env.get(name))
        if op in (":-", "-"):
            use_default = not is_nonempty if op == ":-" else not is_set
            return arg if use_default else env[name]
        if op in (":?", "?"):
            missing = not is_nonempty if op == ":?" else not is_set
            if missing:
                raise ValueError(f"required variable {name} is missing: {arg}")
            return env[name]
        if op in (":+", "+"):
            present = is_nonempty if op == ":+" else is_set
            return arg if present else ""
        return env.get(name, "")

    text = value.replace("$$", "\0")
    text = _INTERPOLATION.sub(replace, text)
    text = _BARE_VARIABLE.sub(lambda m: env.get(m["name"], ""), text)
    return text.replace("\0", "$")


def interpolate_tree(node: Any, env: Mapping[str, str]) -> Any:
    if isinstance(node, str):
        return interpolate(node, env)
    if isinstance(node, list):
        return [interpolate_tree(item, env) for item in node]
    if isinstance(node, dict):
        return {key: interpolate_tree(item, env) for key, item in node.items()}
    return node


def _strings(node: Any) -> Iterator[str]:
    if isinstance(node, str):
        yield node
    elif isinstance(node, list):
        for item in node:
            yield from _strings(item)
    elif isinstance(node, dict):
        for key, item in node.items():
            yield str(key)
            yield from _strings(item)


def interpolation_variables(doc: Any) -> set[str]:
    """Names of every variable the file interpolates (${NAME...} or $NAME)."""
    names: set[str] = set()
    for text in _strings(doc):
        text = text.replace("$$", "")
        names.update(m["name"] for m in _INTERPOLATION.finditer(text))
        names.update(m["name"] for m in _BARE_VARIABLE.finditer(_INTERPOLATION.sub("", text)))
    return names


def environment_of(service: Mapping[str, Any]) -> dict[str, str | None]:
    """A service's `environment` as a dict (list syntax `NAME=value` or `NAME` accepted)."""
    env = service.get("environment") or {}
    if isinstance(env, dict):
        return {str(k): None if v is None else str(v) for k, v in env.items()}
    result: dict[str, str | None] = {}
    for item in env:
        name, sep, value = str(item).partition("=")
        result[name] = value if sep else None
    return result


@dataclass(frozen=True)
class PublishedPort:
    service: str
    host_ip: str
    published: str
    target: str
    protocol: str


def published_ports(doc: Mapping[str, Any], env: Mapping[str, str]) -> list[PublishedPort]:
    """Every published port of every service after interpolation with `env`."""
    ports: list[PublishedPort] = []
    for name, service in (doc.get("services") or {}).items():
        for entry in interpolate_tree(service.get("ports") or [], env):
            if isinstance(entry, dict):
                ports.append(
                    PublishedPort(
                        name,
                        str(entry.get("host_ip", "")),
                        str(entry.get("published", "")),
                        str(entry["target"]),
                        str(entry.get("protocol", "tcp")),
                    )
                )
                continue
            spec, _, protocol = str(entry).partition("/")
            parts = spec.rsplit(":", 2)
            host_ip = parts[0] if len(parts) == 3 else ""
            published = parts[-2] if len(parts) >= 2 else ""
            ports.append(PublishedPort(name, host_ip, published, parts[-1], protocol or "tcp"))
    return ports


def port_binding_problems(doc: Mapping[str, Any], env: Mapping[str, str]) -> list[str]:
    """Ports that, with `env`, would be published on an address other than 127.0.0.1."""
    return [
        f"service {p.service}: port {p.published or '<random>'}->{p.target}/{p.protocol} is "
        f"published on {p.host_ip or 'all interfaces (no host_ip)'}, not {LOOPBACK}"
        for p in published_ports(doc, env)
        if p.host_ip != LOOPBACK
    ]


# ----------------------------------------------------------------------------- Dockerfiles
@dataclass(frozen=True)
class Instruction:
    keyword: str  # upper case: FROM, COPY, RUN, CMD, ...
    arguments: str  # the rest of the (joined) line


def parse_dockerfile(text: str) -> list[Instruction]:
    """Instructions of a Dockerfile, with `\\` line continuations joined and comments dropped."""
    instructions: list[Instruction] = []
    pending = ""
    for raw in text.splitlines():
        line = raw.strip()
        if not pending and (not line or line.startswith("#")):
            continue
        if pending and line.startswith("#"):
            continue  # comment lines inside a continued instruction
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        full = (pending + line).strip()
        pending = ""
        if full:
            keyword, _, rest = full.partition(" ")
            instructions.append(Instruction(keyword.upper(), rest.strip()))
    if pending.strip():
        keyword, _, rest = pending.strip().partition(" ")
        instructions.append(Instruction(keyword.upper(), rest.strip()))
    return instructions


@dataclass(frozen=True)
class Copy:
    sources: tuple[str, ...]
    destination: str
    from_stage: str | None  # --from=... (another stage or image), else the build context


def copies(instructions: list[Instruction]) -> list[Copy]:
    result: list[Copy] = []
    for ins in instructions:
        if ins.keyword not in ("COPY", "ADD"):
            continue
        args = ins.arguments
        words = [str(w) for w in json.loads(args)] if args.startswith("[") else shlex.split(args)
        flags = [w for w in words if w.startswith("--")]
        paths = [w for w in words if not w.startswith("--")]
        from_stage = next((f.split("=", 1)[1] for f in flags if f.startswith("--from=")), None)
        result.append(Copy(tuple(paths[:-1]), paths[-1], from_stage))
    return result


def exec_form(instructions: list[Instruction], keyword: str) -> list[str] | None:
    """The last CMD/ENTRYPOINT in exec (JSON) form, None if there is none."""
    found = [ins for ins in instructions if ins.keyword == keyword]
    if not found:
        return None
    args = found[-1].arguments
    if not args.startswith("["):
        raise ValueError(f"{keyword} {args!r} is in shell form; use the exec (JSON) form")
    return [str(w) for w in json.loads(args)]


def image_env(instructions: list[Instruction]) -> dict[str, str]:
    """ENV NAME=value pairs (the `ENV NAME value` legacy form too)."""
    env: dict[str, str] = {}
    for ins in instructions:
        if ins.keyword != "ENV":
            continue
        words = shlex.split(ins.arguments)
        if words and "=" not in words[0]:
            env[words[0]] = " ".join(words[1:])
            continue
        for word in words:
            name, _, value = word.partition("=")
            env[name] = value
    return env


def dockerignore_patterns(path: Path = DOCKERIGNORE) -> list[str]:
    if not path.is_file():
        return []
    patterns = []
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            patterns.append(line.lstrip("/").rstrip("/"))
    return patterns


def _ignore_match(pattern: str, rel: str) -> bool:
    """Docker's .dockerignore matching: a pattern matches the path or any of its parents."""
    parts = rel.split("/")
    candidates = ["/".join(parts[: i + 1]) for i in range(len(parts))]
    if pattern.startswith("**/"):
        tail = pattern[3:]
        return any(
            fnmatch.fnmatchcase("/".join(parts[i : j + 1]), tail)
            for i in range(len(parts))
            for j in range(i, len(parts))
        )
    return any(fnmatch.fnmatchcase(c, pattern) for c in candidates)


def is_ignored(rel: str, patterns: list[str]) -> bool:
    ignored = False
    for pattern in patterns:  # the last matching pattern wins; `!` re-includes
        negate = pattern.startswith("!")
        if _ignore_match(pattern.lstrip("!"), rel):
            ignored = not negate
    return ignored


def copy_source_problems(
    dockerfile: Path, context: Path = REPO, patterns: list[str] | None = None
) -> list[str]:
    """COPY/ADD sources from the build context that do not exist or that .dockerignore drops."""
    patterns = dockerignore_patterns() if patterns is None else patterns
    problems: list[str] = []
    for copy in copies(parse_dockerfile(dockerfile.read_text(encoding="utf-8"))):
        if copy.from_stage is not None:
            continue
        for source in copy.sources:
            rel = (source[2:] if source.startswith("./") else source).rstrip("/") or "."
            if any(ch in rel for ch in "*?["):
                if not list(context.glob(rel)):
                    problems.append(f"{dockerfile.name}: COPY {source}: matches no file")
                continue
            if not (context / rel).exists():
                problems.append(f"{dockerfile.name}: COPY {source}: no such file or directory")
            elif rel != "." and is_ignored(rel, patterns):
                problems.append(f"{dockerfile.name}: COPY {source}: excluded by .dockerignore")
    return problems


# ----------------------------------------------------------------------------- packages
def workspace_console_scripts(repo: Path = REPO) -> dict[str, str]:
    """Console scripts declared by the workspace members ([project.scripts]), name -> target."""
    root = tomllib.loads((repo / "pyproject.toml").read_text(encoding="utf-8"))
    members = root["tool"]["uv"]["workspace"]["members"]
    scripts: dict[str, str] = {}
    for member in members:
        project = tomllib.loads((repo / member / "pyproject.toml").read_text(encoding="utf-8"))
        scripts.update(project["project"].get("scripts", {}))
    return scripts


def long_flags(argv: list[str]) -> list[str]:
    """The `--flag` words of a command line (`--flag=value` -> `--flag`)."""
    return [w.split("=", 1)[0] for w in argv if w.startswith("--")]


def flags_in_help(flags: list[str], help_text: str) -> list[str]:
    """Flags that do not appear as a whole word in an argparse --help text."""
    return [f for f in flags if not re.search(rf"(?<![\w-]){re.escape(f)}(?![\w-])", help_text)]
