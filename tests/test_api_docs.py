"""docs/api.md and the docstrings name the parameters of every public callable, and no parameter that is gone.

A signature in docs/api.md is a code span (or a fenced block without an ``import``: one that is
not an example) reading ``name(params)`` or ``Class.method(params)``, with the parameters written as
in a ``def``: ``simulate(arm, controller=None, *, duration, ...)``. The parameters of a public
callable are those of ``inspect.signature``; a class's are those of its constructor or of its
classmethods the page writes out (``ArmModel.from_params(arm)``). The docstring half follows
python-control's ``docstrings_test.py``: a numpydoc "Parameters" section names every parameter.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import re
from pathlib import Path

import pytest

import flexarm_pin as fa

API_MD = Path(__file__).resolve().parents[1] / "docs" / "api.md"


def public_object(name: str):
    """The object `name` of ``fa.__all__``, from its module (``fa.linearize`` may be the submodule)."""
    return getattr(importlib.import_module(f"flexarm_pin.{fa._EXPORTS[name]}"), name)


def code_texts(markdown: str) -> list[str]:
    """The inline code spans, and the fenced blocks that are not examples (have no ``import``)."""
    texts = []
    for block in re.findall(r"^```[^\n]*\n(.*?)^```", markdown, flags=re.S | re.M):
        if "import " not in block:
            texts.append(block)
    prose = re.sub(r"^```[^\n]*\n.*?^```", "", markdown, flags=re.S | re.M)
    texts.extend(re.findall(r"`((?:[^`\n]|\n(?!\s*\n))+)`", prose))  # a span may wrap, not cross a paragraph
    return texts


def balanced(text: str, start: int) -> str | None:
    """The text between the parenthesis at `start` and the one that closes it."""
    depth = 0
    for i in range(start, len(text)):
        depth += {"(": 1, ")": -1}.get(text[i], 0)
        if depth == 0:
            return text[start + 1 : i]
    return None


def parameter_names(params: str) -> set[str] | None:
    """The names of ``params`` read as a ``def``'s parameter list, or None if it is no such list."""
    try:
        tree = ast.parse(f"def _f({params}): pass")
    except SyntaxError:
        return None
    a = tree.body[0].args  # type: ignore[attr-defined]
    names = {p.arg for p in [*a.posonlyargs, *a.args, *a.kwonlyargs]}
    names |= {p.arg for p in (a.vararg, a.kwarg) if p is not None}
    return names


def documented_signatures(markdown: str) -> dict[tuple[str, str | None], list[set[str]]]:
    """(public name, method or None) -> the parameter names of each of its signatures on the page."""
    names = "|".join(sorted(map(re.escape, fa.__all__), key=len, reverse=True))
    pattern = re.compile(rf"(?<![\w.])(?:fa\.)?({names})(?:\.(\w+))?\(")
    found: dict[tuple[str, str | None], list[set[str]]] = {}
    for text in code_texts(markdown):
        for m in pattern.finditer(text):
            inner = balanced(text, m.end() - 1)
            params = None if inner is None else parameter_names(inner)
            if params is not None:
                found.setdefault((m.group(1), m.group(2)), []).append(params)
    return found


def signature_names(obj) -> tuple[set[str], bool]:
    """The parameter names of `obj`'s signature, and whether it takes any keyword (``**kw``)."""
    params = inspect.signature(obj).parameters.values()
    names = {p.name for p in params}
    return names, any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


def targets(name: str) -> dict[str | None, object]:
    """What of `name` is called: the object itself, and its public classmethods and attributes."""
    obj = public_object(name)
    found: dict[str | None, object] = {None: obj}
    members = vars(obj) if inspect.isclass(obj) else getattr(obj, "__dict__", {})
    for key, value in members.items():
        if key.startswith("_"):
            continue
        if isinstance(value, (classmethod, staticmethod)) or (not inspect.isclass(obj) and callable(value)):
            found[key] = getattr(obj, key)
    return found


SIGNATURES = documented_signatures(API_MD.read_text())


@pytest.mark.parametrize("name", fa.__all__)
def test_api_md_has_an_entry_naming_every_parameter(name):
    obj = public_object(name)
    assert callable(obj), name  # every public name is a function or a class
    callables = targets(name)
    documented = {method: SIGNATURES[(name, method)] for method in callables if (name, method) in SIGNATURES}
    assert documented, f"docs/api.md has no signature `{name}(...)` (or `{name}.method(...)`)"
    # a class's constructor may be left out where the page gives the classmethods that build it;
    # every other public callable of the name has its own signature
    left_out = sorted(f"{name}.{m}" if m else name for m in callables if m not in documented)
    if inspect.isclass(obj):
        left_out = [label for label in left_out if label != name]
    assert not left_out, f"docs/api.md has no signature of {left_out}"
    for method, spans in documented.items():
        label = name if method is None else f"{name}.{method}"
        wanted, any_keyword = signature_names(callables[method])
        written = set().union(*spans)
        missing = sorted(wanted - written)
        assert not missing, f"docs/api.md leaves out the parameters {missing} of `{label}`"
        if not any_keyword:  # a ``**kw`` callable takes any keyword: `paper_arm(segments=20)`
            for params in spans:
                stale = sorted(params - wanted)
                assert not stale, f"docs/api.md gives `{label}` parameters {stale} it does not take"


def numpydoc_parameters(doc: str) -> set[str] | None:
    """The names the numpydoc "Parameters" section of `doc` documents, or None without one."""
    lines = doc.splitlines()
    for i in range(len(lines) - 1):
        if lines[i].strip() == "Parameters" and set(lines[i + 1].strip()) == {"-"}:
            break
    else:
        return None
    names: set[str] = set()
    body = lines[i + 2 :]
    for j, line in enumerate(body):
        if j + 1 < len(body) and line.strip() and set(body[j + 1].strip()) == {"-"}:
            break  # the next section
        m = re.match(r"^(\*{0,2}\w+(?:\s*,\s*\*{0,2}\w+)*)\s*(?::.*)?$", line)
        if m:
            names |= {part.strip().lstrip("*") for part in m.group(1).split(",")}
    return names


def docstring_cases():
    for name in fa.__all__:
        for method, obj in targets(name).items():
            label = name if method is None else f"{name}.{method}"
            docs = [inspect.getdoc(obj)]
            if method is None and inspect.isclass(obj) and "__init__" in vars(obj):
                docs.append(inspect.getdoc(vars(obj)["__init__"]))
            for doc in docs:
                if doc and numpydoc_parameters(doc) is not None:
                    yield pytest.param(obj, doc, id=label)


@pytest.mark.parametrize(("obj", "doc"), list(docstring_cases()))
def test_numpydoc_parameters_section_names_every_parameter(obj, doc):
    documented = numpydoc_parameters(doc)
    assert documented is not None
    wanted, _ = signature_names(obj)
    missing, stale = sorted(wanted - documented), sorted(documented - wanted)
    assert not missing, f"the Parameters section leaves out {missing}"
    assert not stale, f"the Parameters section names {stale}, which the signature does not take"


def test_the_signature_reader_sees_a_signature_and_not_an_example():
    # the checks above rely on these readings
    found = documented_signatures(
        "`simulate(arm, controller=None, *, duration, data=None) -> RunResult` and "
        '`fa.ArmModel.from_params(fa.paper_arm(segments=20))`, `make_shaper("zv" | "zvd", f)`\n'
        "```python\nimport flexarm_pin as fa\nfa.simulate(arm, ctrl, duration=1.0)\n```\n"
    )
    assert found == {
        ("simulate", None): [{"arm", "controller", "duration", "data"}],
        ("paper_arm", None): [{"segments"}],
    }
    assert numpydoc_parameters("x.\n\nParameters\n----------\na, b : int\n    the a.\n*args\n\nReturns\n-------\nc : int\n") == {
        "a",
        "b",
        "args",
    }
