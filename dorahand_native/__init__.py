"""The compiled build of the emulator and its protocol: which modules mypyc compiles, and the
guard that keeps the build honest.

The emulator (:mod:`firmware_sim`) and the wire formats (:mod:`protocol`) are plain, typed Python.
``make setup`` (``python -m tools.build_native``) also compiles their modules with mypyc — the
compiler that ships with mypy — into C extensions beside their sources: the same code, the same
arithmetic (IEEE doubles in both; ``tests/platform/test_native_build.py`` checks a whole hand's run
bit for bit), several times faster (``finger_board_rtf`` and ``sim_rtf_3f`` in ``python -m
tools.bench`` give both builds' figures). Nothing else changes: the sources stay the truth, mypy
checks them, and the unit tests run on both builds (``make unit`` and ``make unit-pure``).

An extension left behind by an older source must never run in its place. At ``import protocol``
and ``import firmware_sim`` (each calls :func:`install_guard` before any submodule loads) this
module compares the build's manifest (the SHA-256 of each compiled source and the interpreter it
was built for) with the sources on disk; when anything differs, when the manifest is missing, when
the build does not load, or when ``DORAHAND_PURE_PYTHON=1`` is set, every compiled module is
imported from its ``.py`` file instead (all of them: compiled modules call one another's C code
directly, so a mix is not possible), and a stale build says so once in the log.
:func:`native_status` tells which build runs.

Docstrings: mypyc keeps none (a compiled class's ``__doc__`` is its signature, a method's is
None), so ``help()`` would show users nothing. The modules users read in ``help()`` — the
:class:`~firmware_sim.assembly.hand.VirtualHand` and its fault API — stay interpreted
(:data:`NOT_COMPILED`). For the rest, the build also writes every compiled module's own and
its classes' docstrings (:data:`DOCSTRINGS_PATH`), and the guard puts them back on each module
and class as it is imported. Compiled methods and functions keep only their signature
(CPython does not let their ``__doc__`` be set): read the source, or run with
``DORAHAND_PURE_PYTHON=1``.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import json
import logging
import os
import sys
import sysconfig
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

log = logging.getLogger(__name__)

ROOT_DIR = Path(__file__).resolve().parent.parent
COMPILED_PACKAGES = ("firmware_sim",)
"""Packages whose modules are all compiled (but for :data:`NOT_COMPILED`)."""
COMPILED_MODULES = ("protocol.host.framing", "protocol.spi.crc8")
"""Further modules compiled: the protocol's byte-level per-frame work (host-link framing with its
CRC-16, the SPI link's CRC-8), run thousands of times per simulated second. The rest of
:mod:`protocol` stays interpreted: its records and codecs hold wire values typed ``float`` that
are ints at run time, which compiled code would turn into floats (mypyc unboxes ``float``)."""
PACKAGE_DIR = Path(__file__).resolve().parent
MANIFEST_PATH = PACKAGE_DIR / "manifest.json"
DOCSTRINGS_PATH = PACKAGE_DIR / "docstrings.json"
"""The compiled modules' docstrings, ``{module: {"": module doc, class name: class doc}}``,
written by the build beside the manifest (:func:`source_docstrings`)."""
GROUP_NAME = "dorahand_native.group"
"""mypyc's shared library for the whole group: ``dorahand_native/group__mypyc.*.so``."""
SHARED_LIBRARY = GROUP_NAME + "__mypyc"
NO_BUILD = "no compiled build (make setup builds one)"
PURE_PYTHON_ENV = "DORAHAND_PURE_PYTHON"
"""Set to 1 to run every module from its source even where a fresh compiled build exists."""

NOT_COMPILED = frozenset(
    {
        # programs (`python -m` runs only a module's source; a compiled module has no __doc__
        # for its --help)
        "firmware_sim.sim_cli",
        "firmware_sim.bus.echo_node",
        # the API users read in help(): the in-process hand and its fault injection (mypyc
        # keeps no method docstrings); neither runs per tick but for a slot's wiring task
        "firmware_sim.assembly.hand",
        "firmware_sim.assembly.background",
        "firmware_sim.faults",
        # the control channel and its client: sockets and JSON, off the simulation's hot path
        "firmware_sim.sim_control",
        "firmware_sim.sim_remote",
    }
)
"""Modules left interpreted; package ``__init__`` files are never compiled either (the guard must
run in them before anything compiled loads)."""


def compiled_module_names() -> list[str]:
    """Every module the build compiles, sorted (package ``__init__`` files excluded)."""
    names = list(COMPILED_MODULES)
    for package in COMPILED_PACKAGES:
        for path in sorted((ROOT_DIR / package).rglob("*.py")):
            if path.name == "__init__.py":
                continue
            name = ".".join(path.relative_to(ROOT_DIR).with_suffix("").parts)
            if name not in NOT_COMPILED:
                names.append(name)
    return sorted(names)


def source_path(module: str) -> Path:
    """The ``.py`` file of a compiled package's module."""
    return ROOT_DIR.joinpath(*module.split(".")).with_suffix(".py")


def source_digest(module: str) -> str:
    """SHA-256 of a module's source, as the manifest records it."""
    return hashlib.sha256(source_path(module).read_bytes()).hexdigest()


def source_docstrings(module: str) -> dict[str, str]:
    """A module's own docstring (key ``""``) and its top-level classes', from its source."""
    tree = ast.parse(source_path(module).read_text(encoding="utf-8"))
    out: dict[str, str] = {}
    doc = ast.get_docstring(tree, clean=False)
    if doc:
        out[""] = doc
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            doc = ast.get_docstring(node)
            if doc:
                out[node.name] = doc
    return out


def interpreter_tag() -> str:
    """The interpreter an extension must have been built for (its ABI tag)."""
    return str(sysconfig.get_config_var("EXT_SUFFIX"))


SEARCHED_PACKAGES = ("protocol", "firmware_sim")
"""Where extensions of this build (or of an older one, with other modules) may lie."""


def extension_modules() -> list[str]:
    """Every module under :data:`SEARCHED_PACKAGES` with an extension file beside its source."""
    suffix = interpreter_tag()
    found = []
    for package in SEARCHED_PACKAGES:
        for path in sorted((ROOT_DIR / package).rglob("*" + suffix)):
            rel = path.relative_to(ROOT_DIR)
            found.append(".".join((*rel.parts[:-1], path.name.removesuffix(suffix))))
    return found


def compiled_artifacts() -> list[Path]:
    """The extension files of a compiled build now on disk (empty: none), stray ones included."""
    suffix = interpreter_tag()
    found = [source_path(m).with_suffix(suffix) for m in extension_modules()]
    shared = PACKAGE_DIR / (SHARED_LIBRARY.rsplit(".", 1)[1] + suffix)
    if shared.exists():
        found.append(shared)
    return found


@dataclass(frozen=True)
class NativeStatus:
    """Which build of the simulator runs in this process.

    :param compiled: True when the mypyc extensions run.
    :param reason: why it is the pure-Python build (empty when compiled).
    :param modules: how many modules are compiled (0 when pure Python).
    """

    compiled: bool
    reason: str
    modules: int

    def describe(self) -> str:
        """One line for logs and benchmark tables."""
        if self.compiled:
            return f"compiled (mypyc, {self.modules} modules)"
        return f"pure Python ({self.reason})"


def stale_reason() -> str | None:
    """Why the compiled build on disk may not run (None: it matches its sources)."""
    if not MANIFEST_PATH.exists():
        return NO_BUILD
    try:
        manifest = json.loads(MANIFEST_PATH.read_text())
        recorded: dict[str, str] = manifest["modules"]
        tag = manifest["interpreter"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return f"unreadable build manifest {MANIFEST_PATH} ({exc})"
    if tag != interpreter_tag():
        return f"compiled for {tag}, this interpreter is {interpreter_tag()}"
    names = compiled_module_names()
    if sorted(recorded) != names:
        return "the set of modules changed since the build"
    for name in names:
        if recorded[name] != source_digest(name):
            return f"{source_path(name).relative_to(ROOT_DIR)} changed since the build"
    on_disk = extension_modules()
    missing = sorted(set(names) - set(on_disk))
    if missing:
        return f"extension of {missing[0]} missing"
    stray = sorted(set(on_disk) - set(names))
    if stray:
        return f"an extension of {stray[0]} from another build lies beside its source"
    return None


def _load_failure() -> str | None:
    """Load the group's shared library; why it would not load (None: it did).

    A build copied to a machine with another C library, say, is current by its manifest and yet
    cannot load: that must fall back to the sources too, not fail every import.
    """
    try:
        importlib.import_module(SHARED_LIBRARY)
    except ImportError as exc:
        log.warning("the compiled simulator does not load (%s): running it as pure Python", exc)
        return f"the compiled build does not load: {exc}"
    return None


class _SourceFinder(importlib.abc.MetaPathFinder):
    """Imports the listed modules from their ``.py`` files, ignoring extensions beside them."""

    def __init__(self, modules: Sequence[str]) -> None:
        self.modules = frozenset(modules)

    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None,
        target: ModuleType | None = None,
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in self.modules:
            return None
        return importlib.util.spec_from_file_location(fullname, source_path(fullname))


class _DocLoader(importlib.abc.Loader):
    """Loads a compiled module with its own loader, then gives it back its docstrings."""

    def __init__(self, inner: importlib.abc.Loader, docs: dict[str, str]) -> None:
        self.inner = inner
        self.docs = docs

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self.inner.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self.inner.exec_module(module)
        restore_docstrings(module, self.docs)


def restore_docstrings(module: ModuleType, docs: dict[str, str]) -> None:
    """Set ``module.__doc__`` and its classes' ``__doc__`` from ``docs`` where they are empty or
    a compiler's signature line."""
    if "" in docs and not module.__doc__:
        module.__doc__ = docs[""]
    for name, doc in docs.items():
        cls = getattr(module, name, None) if name else None
        if not isinstance(cls, type) or cls.__module__ != module.__name__:
            continue
        current = cls.__doc__ or ""
        if current.strip() and "\n--\n" not in current:
            continue  # a real docstring: leave it
        try:
            cls.__doc__ = doc
        except (AttributeError, TypeError):  # a type that does not allow it
            log.debug("cannot set the docstring of %s.%s", module.__name__, name)


class _DocFinder(importlib.abc.MetaPathFinder):
    """Finds compiled modules as usual and wraps their loader in a :class:`_DocLoader`."""

    def __init__(self, modules: Sequence[str]) -> None:
        self.modules = frozenset(modules)
        self._docs: dict[str, dict[str, str]] | None = None

    def _all_docs(self) -> dict[str, dict[str, str]]:
        if self._docs is None:
            try:
                loaded = json.loads(DOCSTRINGS_PATH.read_text(encoding="utf-8"))
                self._docs = loaded if isinstance(loaded, dict) else {}
            except (OSError, ValueError) as exc:
                log.debug("no docstrings for the compiled modules: %s", exc)
                self._docs = {}
        return self._docs

    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None,
        target: ModuleType | None = None,
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in self.modules:
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        docs = self._all_docs().get(fullname)
        if spec is not None and spec.loader is not None and docs:
            spec.loader = _DocLoader(spec.loader, docs)
        return spec


_status: NativeStatus | None = None


def install_guard() -> NativeStatus:
    """Decide the build for this process (once; ``protocol`` and ``firmware_sim`` call it first)."""
    global _status  # noqa: PLW0603 - one decision per process, made before any submodule loads
    if _status is not None:
        return _status
    artifacts = bool(compiled_artifacts())
    if os.environ.get(PURE_PYTHON_ENV, "") not in ("", "0"):
        reason: str | None = f"{PURE_PYTHON_ENV} is set"
    elif not artifacts:
        reason = NO_BUILD
    else:
        reason = stale_reason()
        if reason is not None:
            log.warning(
                "the compiled simulator is out of date (%s): running it as pure Python; "
                "`make setup` (python -m tools.build_native) rebuilds it",
                reason,
            )
    if reason is None:
        reason = _load_failure()
    if reason is None:
        names = compiled_module_names()
        sys.meta_path.insert(0, _DocFinder(names))
        _status = NativeStatus(compiled=True, reason="", modules=len(names))
    else:
        if artifacts:
            modules = set(compiled_module_names()) | set(extension_modules())
            sys.meta_path.insert(0, _SourceFinder(sorted(modules)))
        _status = NativeStatus(compiled=False, reason=reason, modules=0)
    return _status


def native_status() -> NativeStatus:
    """Which build runs in this process (see the module docstring)."""
    return install_guard()
