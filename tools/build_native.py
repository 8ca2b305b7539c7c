"""Compile the simulator with mypyc (the compiler that ships with mypy) into extensions in place.

::

    python -m tools.build_native            # build if any source changed since the last build
    python -m tools.build_native --force    # rebuild
    python -m tools.build_native --check    # is the build on disk current? (exit 1 if not)
    python -m tools.build_native --clean    # remove the build (back to pure Python)

Which modules, and how a stale build is kept from running: :mod:`dorahand_native`. The C
sources and objects go to ``build/mypyc``; the extensions land beside their sources and the manifest
(``dorahand_native/manifest.json``) is written last, so an interrupted build never counts as a
current one. A build that fails (no C compiler, say) leaves the pure-Python simulator working and
says why; ``--strict`` (what CI uses) makes that an error instead.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import shutil
import sys
import time
import warnings
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import dorahand_native as native

log = logging.getLogger("tools.build_native")

BUILD_DIR = native.ROOT_DIR / "build" / "mypyc"
LOG_PATH = BUILD_DIR / "build.log"
OPT_LEVEL = "3"
JOBS = max(1, os.cpu_count() or 1)
"""C files compiled at once (mypyc writes one per module: ``multi_file``)."""


def _parallel_compile(compiler: Any) -> None:
    """Make ``compiler.compile`` compile its sources :data:`JOBS` at a time.

    setuptools builds one extension's C files one after another, and the whole simulator is one
    extension (one mypyc group, so that modules call each other's C code directly).
    """

    def compile_all(  # noqa: PLR0917 - distutils CCompiler.compile signature
        sources: list[str],
        output_dir: str | None = None,
        macros: Any = None,
        include_dirs: Any = None,
        debug: bool = False,
        extra_preargs: Any = None,
        extra_postargs: Any = None,
        depends: Any = None,
    ) -> list[str]:
        macros, objects, extra, pp_opts, build = compiler._setup_compile(
            output_dir, macros, include_dirs, sources, depends, extra_postargs
        )
        cc_args = compiler._get_cc_args(pp_opts, debug, extra_preargs)

        def one(obj: str) -> None:
            src, ext = build[obj]
            compiler._compile(obj, src, ext, cc_args, extra, pp_opts)

        with ThreadPoolExecutor(JOBS) as pool:
            list(pool.map(one, objects))
        return list(objects)

    compiler.compile = compile_all


def clean() -> int:
    """Remove every extension, the manifest and the C build directory; return how many files."""
    removed = remove_extensions()
    shutil.rmtree(BUILD_DIR, ignore_errors=True)
    return removed


def remove_extensions() -> int:
    """Remove every extension and the manifest (the C build stays, for an incremental build)."""
    removed = 0
    for path in native.compiled_artifacts():
        path.unlink()
        removed += 1
    for path in (native.MANIFEST_PATH, native.DOCSTRINGS_PATH):
        if path.exists():
            path.unlink()
            removed += 1
    return removed


def build() -> None:
    """Compile every module of :func:`dorahand_native.compiled_module_names` in place.

    :raises Exception: whatever mypyc or the C compiler raise (a type error, no compiler).
    """
    from mypyc.build import mypycify
    from setuptools import setup
    from setuptools.command.build_ext import build_ext

    class ParallelBuildExt(build_ext):
        def build_extension(self, ext: Any) -> None:
            _parallel_compile(self.compiler)
            super().build_extension(ext)

    names = native.compiled_module_names()
    paths = [str(native.source_path(n).relative_to(native.ROOT_DIR)) for n in names]
    digests = {n: native.source_digest(n) for n in names}
    remove_extensions()  # none of an older build (another set of modules) may stay behind
    cwd = os.getcwd()
    os.chdir(native.ROOT_DIR)
    try:
        extensions = mypycify(
            paths,
            opt_level=OPT_LEVEL,
            group_name=native.GROUP_NAME,
            target_dir=str(BUILD_DIR),
            multi_file=True,
        )
        for ext in extensions:
            # with a dotted group name mypyc writes the group's header under the package folder
            ext.include_dirs.append(str(BUILD_DIR / "dorahand_native"))
        setup(
            name="dorahand-virtual-native",
            ext_modules=extensions,
            cmdclass={"build_ext": ParallelBuildExt},
            script_args=[
                "--quiet",
                "build_ext",
                "--inplace",
                "--build-temp",
                str(BUILD_DIR / "temp"),
                "--build-lib",
                str(BUILD_DIR / "lib"),
            ],
        )
    finally:
        os.chdir(cwd)
    # the sources must not have changed while they compiled
    if any(native.source_digest(n) != d for n, d in digests.items()):
        raise RuntimeError("a source changed during the build; run it again")
    docs = {n: native.source_docstrings(n) for n in names}  # mypyc keeps none: help() needs them
    native.DOCSTRINGS_PATH.write_text(json.dumps(docs, indent=1, sort_keys=True) + "\n")
    manifest = {
        "interpreter": native.interpreter_tag(),
        "opt_level": OPT_LEVEL,
        "modules": digests,
    }
    native.MANIFEST_PATH.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m tools.build_native",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--force", action="store_true", help="rebuild even if current")
    group.add_argument("--check", action="store_true", help="exit 1 unless the build is current")
    group.add_argument("--clean", action="store_true", help="remove the compiled build")
    parser.add_argument(
        "--strict", action="store_true", help="a failed build is an error (default: a warning)"
    )
    args = parser.parse_args(argv)
    # A handler of its own: setuptools reconfigures the root logger while it builds.
    handler = logging.StreamHandler()
    handler.setFormatter(logging.Formatter("%(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False
    if args.clean:
        log.info("removed %d files of the compiled build", clean())
        return 0
    reason = native.stale_reason()
    if args.check:
        log.info("compiled build: %s", "current" if reason is None else reason)
        return 0 if reason is None else 1
    if reason is None and not args.force:
        log.info("compiled build is current (%d modules)", len(native.compiled_module_names()))
        return 0
    log.info(
        "compiling %d simulator modules with mypyc (%s): up to a minute, seconds if little changed",
        len(native.compiled_module_names()),
        reason or "forced",
    )
    t0 = time.monotonic()
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    try:
        with _output_to(LOG_PATH):
            build()
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - mypyc and distutils raise anything
        remove_extensions()
        tail = "".join(LOG_PATH.read_text(errors="replace").splitlines(keepends=True)[-25:])
        sys.stderr.write(tail)
        what = f"the mypyc build failed ({exc}; the whole log: {LOG_PATH})"
        if args.strict:
            log.error("%s", what)
            return 1
        log.warning("%s: the simulator runs as pure Python", what)
        return 0
    log.info("compiled build ready in %.0f s (log: %s)", time.monotonic() - t0, LOG_PATH)
    return 0


@contextlib.contextmanager
def _output_to(path: Path) -> Iterator[None]:
    """Send this process's stdout and stderr — the C compiler's too — to ``path``."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with path.open("w") as out, warnings.catch_warnings():
        # setuptools reads pyproject.toml again and repeats its deprecation notices
        warnings.simplefilter("ignore")
        os.dup2(out.fileno(), 1)
        os.dup2(out.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


if __name__ == "__main__":
    sys.exit(main())
