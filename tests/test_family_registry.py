"""The model family registry: the descriptors' rules, the built-ins against their code, every
list of families derived from it, entry-point discovery and in-process registration."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import numpy as np
import pytest

from hystcomp import model_registry as reg
from hystcomp.errors import ValidationError
from hystcomp.model_registry import BUILTIN, Family, families, family, register_family

SRC = Path(__file__).resolve().parents[1] / "src" / "hystcomp"
GOOD = dict(name="pi-test", role="forward", model="hystcomp.models.pi:PIModel",
            fit="hystcomp.identification.fit:fit_pi", inverse="analytic", size="n_operators",
            default_size=4, quick_size=2)


@pytest.mark.parametrize("key,value,match", [
    ("name", "Pi", "name of Family must be lower-case words joined by '-'; got 'Pi'"),
    ("name", "pi-", "got 'pi-'"),
    ("name", "-pi", "got '-pi'"),
    ("name", "pi_2", "got 'pi_2'"),
    ("role", "backward", "role of Family 'pi-test' must be one of .*got 'backward'"),
    ("inverse", "numeric", "inverse of Family 'pi-test' must be one of .*got 'numeric'"),
    ("model", "hystcomp.models.pi.PIModel", "model of Family 'pi-test' must be a reference"),
    ("fit", None, "fit of Family 'pi-test' must be a reference 'module:name'; got None"),
    ("c_emitter", "emit_pi", "c_emitter of Family 'pi-test' must be a reference"),
    ("default_size", 0, "default_size of Family 'pi-test' must be an int >= 1; got 0"),
    ("quick_size", True, "quick_size of Family 'pi-test' must be an int >= 1; got True"),
    ("quick_size", 2.0, "got 2.0"),
    ("size", "n operators", "size of Family 'pi-test' must be the fit's keyword"),
    ("tags", {"candidate", "fast"}, "tags of Family 'pi-test' must be among .*got 'fast'"),
])
def test_descriptor_refusals_name_the_field_and_value(key, value, match):
    with pytest.raises(ValidationError, match=match):
        Family(**{**GOOD, key: value})


def test_descriptor_limits_are_accepted_at_the_limit():
    fam = Family(**{**GOOD, "name": "a-b2", "default_size": 1, "quick_size": 1,
                    "tags": ["candidate"], "options": {"monotone": True}})
    assert fam.tags == frozenset({"candidate"}) and fam.default_size == 1
    with pytest.raises(TypeError):
        fam.options["monotone"] = False  # read-only, like the frozen descriptor


@pytest.mark.parametrize("fam", BUILTIN, ids=lambda f: f.name)
def test_builtin_descriptor_matches_its_code(fam):
    fit = fam.load("fit")
    default = inspect.signature(fit).parameters[fam.size].default
    assert fam.default_size == default  # identify's default is the fit function's
    assert fam.quick_size <= fam.default_size
    from hystcomp.model_io import registered_models

    model = fam.load("model")
    assert registered_models()[model.model_type] is model
    if fam.c_emitter is not None:
        from hystcomp.export import c_families

        assert reg.load(fam.compensator_model).__name__ in c_families()


def _model_and_data(name: str):
    """A model of the family ``name`` fitted on a decaying loop, and the record."""
    t = np.arange(3000) * 1e-3
    u = 0.5 + 0.45 * np.exp(-t / 1.5) * np.sin(2 * np.pi * 2 * t)
    from hystcomp.models import PIModel

    y = PIModel(0.5, [0.05, 0.15], [0.4, 0.2])(u)
    x, target = (y, u) if family(name).role == "inverse" else (u, y)
    return family(name).fit_model(u, y, **{family(name).size: 4}).model, x, target


@pytest.mark.parametrize("fam", [f for f in BUILTIN if f.inverse != "none"],
                         ids=lambda f: f.name)
def test_builtin_fit_maps_its_role_and_inverts_by_its_kind(fam):
    model, x, target = _model_and_data(fam.name)
    assert type(model) is fam.load("model")
    assert np.sqrt(np.mean((model(x) - target) ** 2)) < 0.1 * np.ptp(target)
    inverse = model.inverse()
    assert type(inverse) is fam.load("inverse_model")
    assert (fam.inverse == "bisection") == (type(inverse).__name__ == "BisectionInverse")


def test_every_list_of_families_derives_from_the_registry():
    from hystcomp.cli._loop import _is_inverse
    from hystcomp.cli.export import _forward_families
    from hystcomp.cli.identify import FAMILIES
    from hystcomp.identification.selection import candidate_fits
    from hystcomp.models import (BisectionInverse, GeneralizedPIInverse, GeneralizedPIModel,
                                 KPModel, ModifiedPIInverse, ModifiedPIModel, PICreepInverse,
                                 PICreepModel, PIModel, PIPolyInverse, PIPolyModel,
                                 PreisachModel, RatePIInverse, RatePIModel, StopPIModel,
                                 HammersteinInverse, HammersteinModel,
                                 StaticHammersteinInverse, StaticHammersteinModel)
    from hystcomp.models.bisection import _forward_types

    assert list(FAMILIES) == ["pi", "mpi", "gpi", "kp", "preisach", "pi-creep", "rate-pi",
                              "rate-pi-lp", "hammerstein", "hammerstein-static",
                              "hammerstein-lag", "hysteretic-oscillator", "duhem-oscillator",
                              "pi-poly",
                              "inverse-pi"]
    assert list(candidate_fits()) == ["pi", "mpi", "gpi", "kp", "preisach"]
    assert set(_forward_types().values()) == {GeneralizedPIModel, KPModel, PreisachModel}
    assert _forward_families() == (PIModel, ModifiedPIModel, GeneralizedPIModel, PICreepModel,
                                   RatePIModel, HammersteinModel, StaticHammersteinModel,
                                   PIPolyModel)
    inverse = (StopPIModel, ModifiedPIInverse, GeneralizedPIInverse, BisectionInverse,
               PICreepInverse, RatePIInverse, HammersteinInverse, StaticHammersteinInverse,
               PIPolyInverse)
    forward = (PIModel, ModifiedPIModel, GeneralizedPIModel, KPModel, PreisachModel,
               PICreepModel, RatePIModel, HammersteinModel, StaticHammersteinModel, PIPolyModel)
    assert all(_is_inverse(c.__new__(c)) for c in inverse)
    assert not any(_is_inverse(c.__new__(c)) for c in forward)


def _closed_lists(path: Path) -> list[tuple[int, list[str]]]:
    """Literal tuples, lists, sets and dict keys naming two or more built-in families (short
    names, or model classes by name), outside ``__all__``, the package's lazy name table and a
    study's ``candidates`` setting (a choice, not a list of what exists)."""
    names = {f.name for f in BUILTIN}
    classes = {r.rpartition(":")[2] for f in BUILTIN for r in (f.model, f.inverse_model) if r}
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skipped = set()
    for node in ast.walk(tree):
        targets = (node.targets if isinstance(node, ast.Assign) else
                   [node.target] if isinstance(node, ast.AnnAssign) else [])
        if any(isinstance(t, ast.Name) and t.id in ("__all__", "_SOURCES", "candidates")
               for t in targets):
            skipped.update(id(n) for n in ast.walk(node.value))
    hits = []
    for node in ast.walk(tree):
        if id(node) in skipped or not isinstance(node, (ast.Tuple, ast.List, ast.Set,
                                                        ast.Dict)):
            continue
        elts = node.keys if isinstance(node, ast.Dict) else node.elts
        found = {e.value for e in elts if isinstance(e, ast.Constant) and e.value in names
                 | classes}
        found |= {e.id if isinstance(e, ast.Name) else e.attr for e in elts
                  if isinstance(e, (ast.Name, ast.Attribute))
                  and (e.id if isinstance(e, ast.Name) else e.attr) in classes}
        if len(found) >= 2:
            hits.append((node.lineno, sorted(found)))
    return hits


def test_no_source_file_but_the_registry_lists_families():
    hits = {str(p.relative_to(SRC)): _closed_lists(p) for p in sorted(SRC.rglob("*.py"))
            if p.name != "model_registry.py"}
    assert {k: v for k, v in hits.items() if v} == {}
    # the scan finds such a list: the one this registry replaced in cli/_loop.py
    probe = SRC.parent / "probe_closed_list.py"
    try:
        probe.write_text("TYPES = (StopPIModel, ModifiedPIInverse)\nNAMES = ['kp', 'gpi']\n")
        assert _closed_lists(probe) == [(1, ["ModifiedPIInverse", "StopPIModel"]),
                                        (2, ["gpi", "kp"])]
    finally:
        probe.unlink()


class _EntryPoint:
    def __init__(self, name, obj):
        self.name, self._obj = name, obj

    def load(self):
        return self._obj


@pytest.fixture
def entry_points(monkeypatch):
    """Replace the installed entry points of the group by a list the test fills."""
    eps: list[_EntryPoint] = []
    monkeypatch.setattr(reg.metadata, "entry_points",
                        lambda group: eps if group == reg.GROUP else [])
    reg._discovered.cache_clear()
    yield eps
    reg._discovered.cache_clear()


def test_entry_points_add_families_after_the_builtins(entry_points):
    one, two = Family(**GOOD), Family(**{**GOOD, "name": "pi-two"})
    entry_points += [_EntryPoint("b", [two]), _EntryPoint("a", one)]
    assert list(families())[-2:] == ["pi-test", "pi-two"]  # by entry-point name
    assert family("pi-two") is two
    from hystcomp.identification.selection import candidate_fits

    assert "pi-test" not in candidate_fits()  # not tagged "candidate"


@pytest.mark.parametrize("obj,error,match", [
    ("not a family", TypeError, "entry point 'x' of group hystcomp.models must give a "
                                "hystcomp.model_registry.Family; got str"),
    (Family(**{**GOOD, "name": "kp"}), ValidationError,
     "family name 'kp' of entry point 'x' of group hystcomp.models is already taken "
     r"\(model hystcomp.models.preisach:KPModel\)"),
])
def test_entry_point_refusals(entry_points, obj, error, match):
    entry_points.append(_EntryPoint("x", obj))
    with pytest.raises(error, match=match):
        families()


def test_register_family_reaches_select_model_and_refuses_a_taken_name(monkeypatch):
    monkeypatch.setattr(reg, "_REGISTERED", {})
    fam = register_family(Family(**{**GOOD, "tags": {"candidate"}}))
    assert register_family(fam) is fam  # the same descriptor again
    from hystcomp.identification import select_model

    _, u, y = _model_and_data("pi")
    sel = select_model(u, y, candidates=("pi-test",), train_fraction=0.6)
    assert sel.best == "pi-test" and sel.model.thresholds.size == 4
    with pytest.raises(ValidationError, match="family name 'pi-test' of register_family is "
                                              "already taken"):
        register_family(Family(**{**GOOD, "default_size": 5}))
    with pytest.raises(ValidationError, match=r"model family must be one of \[.*\]; got 'x'"):
        family("x")
