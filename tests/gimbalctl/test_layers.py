"""The layers: no module of gimbalctl imports one above its own layer, read from the source.

Every import counts, wherever it stands: at the top, inside a function (lazy), under
``if TYPE_CHECKING:``, or by name (a string passed to ``importlib.import_module`` or kept in a
lazy-name table).  Nothing is imported: the modules are parsed with ``ast``.
"""

from __future__ import annotations

import ast
import functools
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

# Lowest first.  A module may import its own layer or a lower one; a prefix covers the module
# of that name and every module under it.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("base", ("gimbalctl.errors", "gimbalctl.debuglog", "gimbalctl.bounds", "gimbalctl.plain")),
    ("orientation", ("gimbalctl.orientation",)),
    ("config", ("gimbalctl.config",)),
    ("mechanism", ("gimbalctl.mechanism",)),
    ("analysis", ("gimbalctl.analysis",)),
    ("motion", ("gimbalctl.motion",)),
    ("bus", ("gimbalctl.bus",)),
    ("control", ("gimbalctl.control",)),
    ("gimbal", ("gimbalctl.gimbal", "gimbalctl.records")),
    ("servo", ("gimbalctl.servo",)),
    ("plot", ("gimbalctl.plot",)),
    ("serve", ("gimbalctl.serve",)),
    ("cli", ("gimbalctl.cli", "gimbalctl.__main__")),
)

TOP = "gimbalctl"
"""The package itself: outside the layers (its lazy public names may name any module)."""
VERSION_FROM = "serve"
"""The lowest layer that may take ``__version__`` from the top package."""

SOURCE = Path(__file__).resolve().parents[2] / "gimbalctl"


@dataclass(frozen=True, slots=True)
class Import:
    """One arrow: ``importer`` imports ``imported`` (``name`` from it, for a from-import)."""

    importer: str
    imported: str
    kind: str  # "top-level", "lazy", "type-checking" or "by name"
    line: int
    name: str | None = None

    def where(self) -> str:
        return f"{self.kind}, {module_path(self.importer)}:{self.line}"


def module_path(module: str) -> str:
    """The source file of a module, relative to the repository."""
    return modules()[module][0].relative_to(SOURCE.parent).as_posix()


@functools.cache
def modules() -> dict[str, tuple[Path, ast.Module]]:
    """{dotted name: (file, parsed source)} of every module and package in gimbalctl."""
    found: dict[str, tuple[Path, ast.Module]] = {}
    for path in sorted(SOURCE.rglob("*.py")):
        parts = path.relative_to(SOURCE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = (path, ast.parse(path.read_bytes(), filename=str(path)))
    return found


def is_package(module: str) -> bool:
    return modules()[module][0].name == "__init__.py"


@functools.cache
def layer_of(module: str) -> int | None:
    """The index in LAYERS of the layer a module belongs to, or None when none covers it."""
    for index, (_, prefixes) in enumerate(LAYERS):
        if any(module == prefix or module.startswith(prefix + ".") for prefix in prefixes):
            return index
    return None


def describe(module: str) -> str:
    layer = layer_of(module)
    return module if layer is None else f"{module} ({LAYERS[layer][0]}, layer {layer})"


def resolve(importer: str, level: int, module: str | None) -> str:
    """The absolute name of ``from <level dots><module> import ...`` written in ``importer``."""
    if not level:
        return module or ""
    package = importer.split(".") if is_package(importer) else importer.split(".")[:-1]
    base = package[:len(package) - (level - 1)]
    return ".".join([*base, module] if module else base)


def is_type_checking(test: ast.expr) -> bool:
    """``TYPE_CHECKING`` or ``typing.TYPE_CHECKING`` (whichever way it was defined)."""
    return ((isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
            or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"))


def is_import_module(func: ast.expr) -> bool:
    """``importlib.import_module``, ``import_module`` or ``__import__``."""
    return ((isinstance(func, ast.Attribute) and func.attr == "import_module")
            or (isinstance(func, ast.Name) and func.id in {"import_module", "__import__"}))


class _Reader(ast.NodeVisitor):
    """Collects the imports of one module, each with the way it is made."""

    def __init__(self, importer: str) -> None:
        self.importer = importer
        self.lazy = False
        self.type_checking = False
        self.named: set[int] = set()  # string constants already taken as import_module's
        self.found: list[Import] = []

    def kind(self) -> str:
        return "type-checking" if self.type_checking else "lazy" if self.lazy else "top-level"

    def add(self, imported: str, node: ast.AST, kind: str | None = None,
            name: str | None = None) -> None:
        if imported == TOP or imported.startswith(TOP + "."):
            self.found.append(Import(self.importer, imported, kind or self.kind(),
                                     getattr(node, "lineno", 0), name))

    def visit_If(self, node: ast.If) -> None:
        if not is_type_checking(node.test):
            self.generic_visit(node)
            return
        self.visit(node.test)
        outer, self.type_checking = self.type_checking, True
        for child in node.body:
            self.visit(child)
        self.type_checking = outer
        for child in node.orelse:  # the runtime branch
            self.visit(child)

    def _function(self, node: ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda) -> None:
        """The body runs when called; decorators, defaults and annotations when defined."""
        body: list[ast.AST] = [node.body] if isinstance(node, ast.Lambda) else [*node.body]
        for child in ast.iter_child_nodes(node):
            if not any(child is part for part in body):
                self.visit(child)
        outer, self.lazy = self.lazy, True
        for child in body:
            self.visit(child)
        self.lazy = outer

    def visit_FunctionDef(self, node: ast.FunctionDef) -> None:
        self._function(node)

    def visit_AsyncFunctionDef(self, node: ast.AsyncFunctionDef) -> None:
        self._function(node)

    def visit_Lambda(self, node: ast.Lambda) -> None:
        self._function(node)

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self.add(alias.name, node)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        source = resolve(self.importer, node.level, node.module)
        known = modules()
        for alias in node.names:
            submodule = f"{source}.{alias.name}"
            if submodule in known:  # from gimbalctl.mechanism import limits
                self.add(submodule, node)
            else:
                self.add(source, node, name=alias.name)

    def visit_Call(self, node: ast.Call) -> None:
        if is_import_module(node.func) and node.args:
            first = node.args[0]
            if isinstance(first, ast.Constant) and isinstance(first.value, str):
                self.named.add(id(first))
                name = first.value
                if name.startswith("."):
                    package = node.args[1] if len(node.args) > 1 else next(
                        (k.value for k in node.keywords if k.arg == "package"), None)
                    if isinstance(package, ast.Constant) and isinstance(package.value, str):
                        anchor = package.value
                    elif isinstance(package, ast.Name) and package.id == "__package__":
                        anchor = resolve(self.importer, 1, None)
                    else:
                        anchor = ""
                    level = len(name) - len(name.lstrip("."))
                    base = anchor.split(".")[:len(anchor.split(".")) - (level - 1)]
                    name = ".".join([*base, name.lstrip(".")] if name.lstrip(".") else base)
                self.add(name, node)
        self.generic_visit(node)

    def visit_Constant(self, node: ast.Constant) -> None:
        """A lazy-name table's entry: the exact name of a module, or ``"module:attribute"``."""
        if not isinstance(node.value, str) or id(node) in self.named:
            return
        module = node.value.partition(":")[0]
        if self.importer == TOP:  # its table of public names' homes
            if module.startswith(TOP + "."):
                self.add(module, node, kind="by name")
        elif module.startswith(TOP + ".") and module in modules():
            self.add(module, node, kind="by name")


@functools.cache
def imports() -> tuple[Import, ...]:
    """Every arrow from every module of gimbalctl, in module and line order."""
    found: list[Import] = []
    for module, (_, tree) in modules().items():
        reader = _Reader(module)
        reader.visit(tree)
        found += sorted(reader.found, key=lambda i: (i.line, i.imported))
    return tuple(found)


def imports_of_the_top_package() -> Iterator[Import]:
    """The arrows into the top package itself (not through it to a submodule)."""
    return (i for i in imports() if i.imported == TOP and i.importer != TOP)


def test_every_module_is_placed_in_a_layer() -> None:
    """A module no layer covers (a new folder, say) fails until LAYERS places it."""
    named = {i.imported for i in imports()} - {TOP}
    unplaced = sorted(m for m in {*modules(), *named} - {TOP} if layer_of(m) is None)
    assert not unplaced, "no layer in test_layers.LAYERS covers:\n  " + "\n  ".join(unplaced)


def test_no_import_runs_up_the_layers() -> None:
    """Every arrow, lazy and type-checking ones too, points to its own layer or a lower one."""
    arrows = []
    for i in imports():
        if i.importer == TOP or i.imported == TOP:
            continue
        low, high = layer_of(i.importer), layer_of(i.imported)
        if low is not None and high is not None and high > low:
            arrows.append(f"{describe(i.importer)} imports {describe(i.imported)} [{i.where()}]")
    upward = list(dict.fromkeys(arrows))  # one line per arrow (a from-import has many names)
    assert not upward, (f"{len(upward)} imports run up the layers:\n  " + "\n  ".join(upward))


def test_only_the_version_is_taken_from_the_top_package() -> None:
    """Inside gimbalctl the top package is imported for ``__version__`` only, from serve up."""
    lowest = [name for name, _ in LAYERS].index(VERSION_FROM)
    wrong: list[str] = []
    for i in imports_of_the_top_package():
        layer = layer_of(i.importer)
        if i.name == "__version__" and layer is not None and layer >= lowest:
            continue
        what = f"{i.name} from {TOP}" if i.name else TOP
        why = ("__version__ only from the serve layer up" if i.name == "__version__"
               else "only __version__ may come from the top package")
        wrong.append(f"{describe(i.importer)} imports {what}: {why} [{i.where()}]")
    assert not wrong, "imports of the top package:\n  " + "\n  ".join(wrong)


def test_every_module_has_a_docstring() -> None:
    """Every module and package ``__init__`` says what it is for."""
    missing = sorted(module_path(m) for m, (_, tree) in modules().items()
                     if not (ast.get_docstring(tree) or "").strip())
    assert not missing, "no module docstring:\n  " + "\n  ".join(missing)
