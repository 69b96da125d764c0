"""Where the bundled PDDL domains live, installed or in a source checkout."""

from __future__ import annotations

import importlib
from pathlib import Path


def domains_root() -> Path:
    """The folder holding one sub-folder per bundled domain.

    In a source checkout it is the top-level ``pddl_domains/`` folder next to
    ``sb3_prl/``; in a wheel, that folder is installed as the package
    ``sb3_prl.pddl_domains``.
    """
    checkout = Path(__file__).resolve().parents[2] / "pddl_domains"
    if (checkout / "__init__.py").is_file():
        return checkout
    installed = importlib.import_module("sb3_prl.pddl_domains")
    return Path(str(installed.__file__)).parent


def bundled_domains() -> list[str]:
    """The names of the bundled domains."""
    return sorted(p.name for p in domains_root().iterdir() if (p / "domain.pddl").is_file())


def domain_files(name: str, problem: str = "problem.pddl") -> tuple[Path, Path]:
    """The (domain, problem) paths of a bundled domain, e.g. ``domain_files("keydoor")``."""
    folder = domains_root() / name
    if not (folder / "domain.pddl").is_file():
        raise FileNotFoundError(
            f"no bundled PDDL domain {name!r} in {domains_root()}; bundled: {bundled_domains()}"
        )
    problem_path = folder / problem
    if not problem_path.is_file():
        raise FileNotFoundError(f"no problem {problem!r} in bundled domain {name!r} ({folder})")
    return folder / "domain.pddl", problem_path


def resolve_pddl(domain: str | Path, problem: str | Path) -> tuple[Path, Path]:
    """Paths as given, or a bundled domain's files when given its bare name.

    A bundled domain's name means that domain, even where the current folder holds a
    file of that name: ``"keydoor"`` means its ``domain.pddl`` as the domain and its
    ``problem.pddl`` as the problem. Any other bare name (no folder, no suffix) must be
    an existing file.

    :raises FileNotFoundError: for a bare name that is neither.
    """

    def resolve(value: str | Path, kind: str) -> Path:
        path = Path(value)
        folder = domains_root() / str(value)
        if isinstance(value, str) and len(path.parts) == 1 and (folder / "domain.pddl").is_file():
            return folder / f"{kind}.pddl"
        if path.exists() or path.suffix or len(path.parts) > 1:
            return path
        if not folder.is_dir():
            raise FileNotFoundError(
                f"{kind} {value!r} is neither a file nor a bundled domain ({bundled_domains()})"
            )
        return folder / f"{kind}.pddl"

    return resolve(domain, "domain"), resolve(problem, "problem")
