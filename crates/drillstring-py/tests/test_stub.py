"""The type stub names what the module has, and every call carries its docstring."""

import ast
import inspect
import pathlib

import drillstring as ds

STUB = pathlib.Path(__file__).resolve().parents[1] / "drillstring.pyi"


def stub_names():
    tree = ast.parse(STUB.read_text())
    names = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            members = {n.name for n in node.body if isinstance(n, ast.FunctionDef)} if isinstance(node, ast.ClassDef) else set()
            names[node.name] = members
        elif isinstance(node, ast.AnnAssign):
            names[node.target.id] = set()
    return names


def test_the_stub_and_the_module_name_the_same_things():
    stub = stub_names()
    # The package's own names, not the compiled module it re-exports them from.
    public = {n for n in dir(ds) if not n.startswith("_") and not inspect.ismodule(getattr(ds, n))}
    assert public | {"__version__"} == {n for n in stub if n not in ("Columns", "Progress")}
    for name, members in stub.items():
        for member in members - {"__eq__"}:
            assert hasattr(getattr(ds, name), member), f"{name}.{member}"


def test_every_call_and_class_has_a_docstring():
    for name in (n for n in dir(ds) if not n.startswith("_")):
        assert getattr(ds, name).__doc__, name
    assert ds.simulate.__doc__.startswith("Integrates `case`")
