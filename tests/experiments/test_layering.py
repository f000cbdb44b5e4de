"""The experiments sit above the closed loop: nothing in simnav below them (trials included) imports them."""

import ast
from pathlib import Path

import simnav

PACKAGE = Path(simnav.__file__).parent
ABOVE = {"experiments", "cli.py", "__main__.py"}


def imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names |= {f"{node.module}.{alias.name}" for alias in node.names}
    return names


def test_no_module_below_the_experiments_imports_them():
    offenders = [str(path.relative_to(PACKAGE)) for path in sorted(PACKAGE.rglob("*.py"))
                 if path.relative_to(PACKAGE).parts[0] not in ABOVE
                 and any(name == "simnav.experiments" or name.startswith("simnav.experiments.")
                         for name in imported_modules(path))]
    assert not offenders, f"these modules import simnav.experiments: {offenders}"
    assert (PACKAGE / "trials" / "loop.py").is_file()  # the scan looked at the package's own files
