"""help() shows the docstrings in the compiled build too (mypyc keeps none by itself)."""

from __future__ import annotations

import ast
import inspect
import types

import dorahand_native
from dorahand_native import restore_docstrings, source_docstrings
from firmware_sim.assembly import finger_board
from firmware_sim.assembly.finger_board import FingerBoard
from firmware_sim.assembly.hand import VirtualHand
from firmware_sim.faults import FaultInjector


def _class_doc(module: str, name: str) -> str | None:
    tree = ast.parse(dorahand_native.source_path(module).read_text(encoding="utf-8"))
    node = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == name)
    return ast.get_docstring(node)


def test_compiled_modules_and_classes_have_their_source_docstrings() -> None:
    module = "firmware_sim.assembly.finger_board"
    assert inspect.getdoc(FingerBoard) == _class_doc(module, "FingerBoard")
    assert finger_board.__doc__ and finger_board.__doc__.startswith("One finger module")


def test_the_in_process_hand_s_methods_have_docstrings_in_every_build() -> None:
    for method in (VirtualHand.advance, VirtualHand.connect, VirtualHand.run_in_background):
        assert inspect.getdoc(method), method
    assert inspect.getdoc(FaultInjector.unplug)
    assert "firmware_sim.assembly.hand" in dorahand_native.NOT_COMPILED


def test_source_docstrings_reads_the_module_and_its_classes() -> None:
    docs = source_docstrings("firmware_sim.assembly.finger_board")
    assert docs[""].startswith("One finger module")
    assert docs["FingerBoard"] == _class_doc("firmware_sim.assembly.finger_board", "FingerBoard")


def test_restore_replaces_only_empty_or_signature_docs() -> None:
    mod = types.ModuleType("fake_compiled")

    class Empty:
        pass

    class Signature:
        pass

    class Documented:
        """Its own."""

    for cls in (Empty, Signature, Documented):
        cls.__module__ = mod.__name__
        setattr(mod, cls.__name__, cls)
    Empty.__doc__ = ""
    Signature.__doc__ = "Signature(x)\n--\n\n"
    restore_docstrings(
        mod, {"": "The module.", "Empty": "E.", "Signature": "S.", "Documented": "D."}
    )
    assert (mod.__doc__, Empty.__doc__, Signature.__doc__) == ("The module.", "E.", "S.")
    assert Documented.__doc__ == "Its own."
