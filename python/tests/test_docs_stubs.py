"""Every public name has a docstring, and the type stubs list exactly the module's names."""
import ast
import inspect
import pathlib

import nlcs

STUBS = pathlib.Path(__file__).resolve().parents[1] / "nlcs.pyi"


def public(obj):
    return {n for n in dir(obj) if not n.startswith("_")}


def test_every_public_name_has_a_docstring():
    missing = []
    assert nlcs.__doc__
    for name in public(nlcs) - {"__version__", "git_commit"}:
        obj = getattr(nlcs, name)
        if not isinstance(obj, (str, int, float)) and not (obj.__doc__ or "").strip():
            missing.append(name)
        if inspect.isclass(obj) and obj.__module__ == "nlcs" and not issubclass(obj, BaseException):
            for member in public(obj):
                attr = inspect.getattr_static(obj, member)
                doc = getattr(attr, "__doc__", None) or getattr(getattr(obj, member), "__doc__", None)
                if not (doc or "").strip():
                    missing.append(f"{name}.{member}")
    assert not missing, missing


def test_stubs_list_the_module_names():
    tree = ast.parse(STUBS.read_text())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            members[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)
                                  and not n.name.startswith("_")}
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            top.add(node.target.id)
    # Type aliases (ArrayLike2D = ...) are plain assignments, not names of the module.
    assert public(nlcs) == top - {"__version__"}, public(nlcs) ^ (top - {"__version__"})
    for cls, names in members.items():
        if names:
            assert public(getattr(nlcs, cls)) == names, (cls, public(getattr(nlcs, cls)) ^ names)
