"""``identify``'s per-family fit options, declared by the families' registry descriptors
(:class:`hystcomp.model_registry.FitOption`): pi-poly's ``--degree``/``--even``, the
hysteretic oscillator's ``--degree`` (odd, other bounds than pi-poly's), hammerstein's
``--na``/``--nb``, pi-creep's ``--n-creep``/``--creep-range``; each at a non-default value (the
fitted model has it, and is the library's fit with it) and at its limits from both sides, for
each family that offers it, and refused in one line for a family that does not offer it."""

from __future__ import annotations

import inspect
from pathlib import Path

import click
import numpy as np
import pytest

from hystcomp.cli import identify as identify_module
from hystcomp.cli.main import cli, main
from hystcomp.datasets import load_csv
from hystcomp.errors import ValidationError
from hystcomp.model_io import load_model, read_provenance
from hystcomp.model_registry import (BUILTIN, OPTION_KINDS, Family, FitOption, families,
                                     register_family)

from ._cli import error_line
from .test_creep import _model as _creep_plant, _steps
from .test_hammerstein import _plant as _hammerstein_plant, _sines
from .test_oscillator import TS as _OSC_TS, _force, _true as _oscillator
from .test_pi_poly import _bipolar, _bouc_wen_plant


def _write(path: Path, ts: float, u: np.ndarray, y: np.ndarray) -> Path:
    t = np.arange(u.size) * ts
    path.write_text("t [s],u [V],y [um]\n" + "".join(
        f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(t.tolist(), u.tolist(), y.tolist())),
        encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def records(tmp_path_factory) -> dict[str, Path]:
    """A record of each family's own kind of plant (as in its test file), seeded noise."""
    folder = tmp_path_factory.mktemp("records")
    rng = np.random.default_rng(23)
    u = _bipolar(2000)
    bf = _write(folder / "bf.csv", 1e-3, u,
                _bouc_wen_plant(u) + 2e-3 * rng.standard_normal(u.size))
    u = _sines([2, 10, 30], cycles=4)
    ham = _write(folder / "ham.csv", 1e-3, u,
                 _hammerstein_plant()(u) + 1e-3 * rng.standard_normal(u.size))
    u = _steps(1, 12, 300)
    hold = _write(folder / "hold.csv", 1e-2, u,
                  _creep_plant()(u) + 1e-3 * rng.standard_normal(u.size))
    u = _force(2000)
    osc = _write(folder / "osc.csv", _OSC_TS, u, _oscillator(coefficients=[2e-6])(u))
    return {"pi-poly": bf, "hammerstein": ham, "pi-creep": hold, "hysteretic-oscillator": osc}


def _identify(record: Path, family: str, out: Path, *options: str) -> int:
    return main(["identify", str(record), "--family", family, "--n-operators", "4", "--no-plot",
                 "-o", str(out), *options])


def _library(record: Path, family: str, **options):
    """The family's fit by the library, as identify calls it (4 operators, the record's
    sample time and units)."""
    data = load_csv(record)
    fam = families()[family]
    timed = {"sample_time": data.sample_time} if "timed" in fam.tags else {}
    return fam.fit_model(data.u, data.y, n_operators=4, input_unit=data.input_unit,
                         output_unit=data.output_unit, **timed, **options).model


def test_pi_poly_degree_and_even(records, tmp_path, capsys):
    rec = records["pi-poly"]
    assert _identify(rec, "pi-poly", tmp_path / "d3.json", "--degree", "3") == 0
    assert "fitting pi-poly with 4 operators, --degree 3 on" in capsys.readouterr().out
    model = load_model(tmp_path / "d3.json")
    assert model.degree == 3 and model == _library(rec, "pi-poly", degree=3)
    assert read_provenance(tmp_path / "d3.json")["fit_settings"]["degree"] == 3
    # --even: only a_2 and a_4 of a degree-4 map are fitted, a_1 and a_3 stay zero
    assert _identify(rec, "pi-poly", tmp_path / "e4.json", "--degree", "4", "--even") == 0
    model = load_model(tmp_path / "e4.json")
    assert model.degree == 4 and model.coefficients[[0, 2]].tolist() == [0.0, 0.0]
    assert np.all(model.coefficients[[1, 3]] != 0.0)
    # the lower limit: a linear map (degree 1) is fitted, degree 0 is refused by the parser
    assert _identify(rec, "pi-poly", tmp_path / "d1.json", "--degree", "1") == 0
    assert load_model(tmp_path / "d1.json").degree == 1


@pytest.mark.parametrize("family, options, message", [
    ("pi-poly", ["--degree", "0"], "must be 1<=x<=8 for pi-poly; got 0"),
    ("pi-poly", ["--degree", "9"], "must be 1<=x<=8 for pi-poly; got 9"),
    ("hysteretic-oscillator", ["--degree", "0"], "must be 1, 3, 5 or 7 for "
                                                 "hysteretic-oscillator; got 0"),
    ("hysteretic-oscillator", ["--degree", "2"], "must be 1, 3, 5 or 7 for "
                                                 "hysteretic-oscillator; got 2"),
    # pi-poly's upper limit is beyond the oscillator's
    ("hysteretic-oscillator", ["--degree", "8"], "must be 1, 3, 5 or 7 for "
                                                 "hysteretic-oscillator; got 8"),
    ("hysteretic-oscillator", ["--degree", "9"], "must be 1, 3, 5 or 7 for "
                                                 "hysteretic-oscillator; got 9"),
    ("hammerstein", ["--na", "-1"], "must be x>=0 for hammerstein; got -1"),
    ("hammerstein", ["--nb", "0"], "must be x>=1 for hammerstein; got 0"),
    ("pi-creep", ["--n-creep", "0"], "must be x>=1 for pi-creep; got 0"),
    ("pi-creep", ["--creep-range", "0", "1"], "must be x>0 for pi-creep; got 0"),
    ("pi-creep", ["--creep-range", "1", "1"], "must be LOW HIGH with LOW < HIGH; got 1 1"),
])
def test_values_beyond_the_limits_are_refused_in_one_line(family, options, message, records,
                                                          tmp_path, capsys):
    assert _identify(records[family], family, tmp_path / "m.json", *options) == 2
    assert error_line(capsys) == f"hystcomp: error: Invalid value for {options[0]}: {message}"
    assert not (tmp_path / "m.json").exists()


@pytest.mark.parametrize("options, message", [
    (["--degree", "2.5"], "Invalid value for '--degree': '2.5' is not a valid integer."),
    (["--creep-range", "1", "nan"], "Invalid value for '--creep-range': 'nan' is not a finite"),
])
def test_values_not_of_the_kind_are_refused_by_the_parser(options, message, records, tmp_path,
                                                          capsys):
    assert _identify(records["pi-creep"], "pi-creep", tmp_path / "m.json", *options) == 2
    assert error_line(capsys).startswith(f"hystcomp: error: {message}")


def test_the_upper_limit_of_degree_is_the_models_and_is_accepted():
    from hystcomp.models.pi_poly import MAX_DEGREE

    opt = next(o for o in families()["pi-poly"].fit_options if o.keyword == "degree")
    assert opt.high == MAX_DEGREE
    ctx = cli.commands["identify"].make_context("identify", ["d.csv", "-o", "m.json",
                                                             "--degree", str(MAX_DEGREE)])
    assert ctx.params["degree"] == MAX_DEGREE


def test_oscillator_degree_at_its_limits_is_the_librarys_fit(records, tmp_path, capsys):
    """The oscillator takes the odd degrees pi-poly's bounds do not describe: 3 fits the
    cubic map of its own plant (a_3 of it), 7 (its upper limit, within pi-poly's too) three
    coefficients, 1 (the lower limit) none; each the library's fit with that degree; and the
    operator count of its plays is --n-operators."""
    rec = records["hysteretic-oscillator"]
    assert _identify(rec, "hysteretic-oscillator", tmp_path / "o3.json", "--degree", "3") == 0
    assert "fitting hysteretic-oscillator with 4 operators, --degree 3 on" \
        in capsys.readouterr().out
    model = load_model(tmp_path / "o3.json")
    assert model.coefficients.size == 1 and model.thresholds.size == 4
    assert model == _library(rec, "hysteretic-oscillator", degree=3)
    assert read_provenance(tmp_path / "o3.json")["fit_settings"]["degree"] == 3
    assert _identify(rec, "hysteretic-oscillator", tmp_path / "o7.json", "--degree", "7") == 0
    model = load_model(tmp_path / "o7.json")
    assert model.coefficients.size == 3
    assert model == _library(rec, "hysteretic-oscillator", degree=7)
    assert _identify(rec, "hysteretic-oscillator", tmp_path / "o1.json", "--degree", "1",
                     "--n-operators", "2") == 0
    model = load_model(tmp_path / "o1.json")
    assert model.coefficients.size == 0 and model.thresholds.size == 2


def test_pi_poly_degree_at_the_oscillators_upper_limit_and_beyond(records, tmp_path):
    """pi-poly is checked against its own bounds, not the oscillator's choices: an even
    degree and 8 are accepted."""
    rec = records["pi-poly"]
    for degree in (2, 8):
        out = tmp_path / f"d{degree}.json"
        assert _identify(rec, "pi-poly", out, "--degree", str(degree)) == 0
        assert load_model(out).degree == degree


def test_hammerstein_orders(records, tmp_path, capsys):
    rec = records["hammerstein"]
    assert _identify(rec, "hammerstein", tmp_path / "h.json", "--na", "1", "--nb", "3") == 0
    assert "--na 1, --nb 3 on" in capsys.readouterr().out
    model = load_model(tmp_path / "h.json")
    assert model.orders == (1, 3) and model == _library(rec, "hammerstein", na=1, nb=3)
    # the lower limits: no pole and one numerator coefficient (a static gain after H)
    assert _identify(rec, "hammerstein", tmp_path / "h0.json", "--na", "0", "--nb", "1") == 0
    assert load_model(tmp_path / "h0.json").orders == (0, 1)


def test_pi_creep_lags_and_their_range(records, tmp_path, capsys):
    rec = records["pi-creep"]
    assert _identify(rec, "pi-creep", tmp_path / "c3.json", "--n-creep", "3") == 0
    model = load_model(tmp_path / "c3.json")
    assert model.n_creep == 3 and model == _library(rec, "pi-creep", n_creep=3)
    # one lag (the lower limit) in a given range: its rate is the range's lower end
    capsys.readouterr()
    assert _identify(rec, "pi-creep", tmp_path / "c1.json", "--n-creep", "1",
                     "--creep-range", "0.05", "2") == 0
    assert "--n-creep 1, --creep-range 0.05 2 on" in capsys.readouterr().out
    model = load_model(tmp_path / "c1.json")
    assert model.creep_rates.tolist() == [0.05]
    assert model == _library(rec, "pi-creep", n_creep=1, creep_range=(0.05, 2.0))
    # two lags at the ends of the range, the lower end clipped to 1/duration of the record
    duration = load_csv(rec).u.size * 1e-2
    assert _identify(rec, "pi-creep", tmp_path / "c2.json", "--n-creep", "2",
                     "--creep-range", "0.001", "2") == 0
    assert load_model(tmp_path / "c2.json").creep_rates == pytest.approx(
        [1.0 / duration, 2.0], rel=1e-12)


def _flag(keyword: str) -> str:
    return "--" + keyword.replace("_", "-")


def _value(opt: FitOption) -> list[str]:
    return {"flag": [], "range": ["0.1", "1"]}.get(opt.kind, ["2"])


@pytest.mark.parametrize("keyword", sorted(identify_module.FIT_OPTIONS))
@pytest.mark.parametrize("family", ["pi", "auto", "inverse-pi"])
def test_an_option_of_another_family_is_one_line_naming_the_family(keyword, family, records,
                                                                    tmp_path, capsys):
    """Every fit option of the registry, given with a family that does not offer it: exit
    2, one line naming the option, the families that offer it and the family given; no file
    written."""
    owners = [name for name, _ in identify_module.FIT_OPTIONS[keyword]]
    opt = identify_module.FIT_OPTIONS[keyword][0][1]
    assert family not in owners
    argv = ["identify", str(records["pi-creep"]), "--family", family, _flag(keyword),
            *_value(opt), "-o", str(tmp_path / "m.json")]
    assert main(argv) == 2
    assert error_line(capsys) == (f"hystcomp: error: Invalid value for {_flag(keyword)}: "
                                  f"applies to {', '.join(owners)} only, not {family!r}")
    assert not list(tmp_path.iterdir())


def test_every_builtin_fit_option_is_its_fits_keyword_and_default():
    """The descriptor's default is the fit function's, and its keyword one the fit takes;
    identify offers each with its family named in the help."""
    offered = 0
    help_text = cli.commands["identify"].get_help(click.Context(cli.commands["identify"]))
    for fam in BUILTIN:
        params = inspect.signature(fam.load("fit")).parameters
        for opt in fam.fit_options:
            assert opt.keyword in params, (fam.name, opt.keyword)
            default = params[opt.keyword].default
            assert (tuple(default) if opt.kind == "range" else default) == opt.default
            assert opt.kind in OPTION_KINDS and opt.flag in help_text
            # without white space: the help wraps lines at spaces and at hyphens
            assert "".join(f"{fam.name}: {opt.help}".split()) in "".join(help_text.split())
            if opt.allowed:
                assert f"allowed:{opt.allowed}".replace(" ", "") in "".join(help_text.split())
            offered += 1
    assert offered == 11


_GOOD = dict(name="pi-opt", role="forward", model="hystcomp.models.pi:PIModel",
             fit="hystcomp.identification.fit:fit_pi", inverse="analytic", size="n_operators",
             default_size=4, quick_size=2)


@pytest.mark.parametrize("kwargs, match", [
    (dict(keyword="Degree", kind="int", help="x"), "keyword of FitOption must be a lower-case"),
    (dict(keyword="2x", kind="int", help="x"), "got '2x'"),
    (dict(keyword="degree", kind="str", help="x"), "kind of FitOption 'degree' must be one of"),
    (dict(keyword="degree", kind="int", help=" "), "help of FitOption 'degree' must be a non"),
    (dict(keyword="even", kind="flag", help="x", low=0), "low of FitOption 'even' must be None "
                                                         r"\(kind 'flag'\); got 0"),
    (dict(keyword="degree", kind="int", help="x", high="8"), "high of FitOption 'degree' must "
                                                             "be None or a real number"),
    (dict(keyword="degree", kind="int", help="x", low=3, high=3), "low of FitOption 'degree' "
                                                                  "must be < high"),
    (dict(keyword="degree", kind="int", help="x", low_open=1), "low_open of FitOption"),
    (dict(keyword="even", kind="flag", help="x", choices=(1, 2)), "choices of FitOption 'even' "
                                                                   "must be None for a 'flag'"),
    (dict(keyword="degree", kind="int", help="x", low=1, choices=(1, 3)), "must be None for an? "
                                                                          "'int' option or one "
                                                                          "with bounds"),
    (dict(keyword="degree", kind="int", help="x", choices=()), r"must be distinct int values; "
                                                               r"got \(\)"),
    (dict(keyword="degree", kind="int", help="x", choices=(1, 1.5)), "distinct int values"),
    (dict(keyword="degree", kind="int", help="x", choices=(1, 1)), "distinct int values"),
    (dict(keyword="degree", kind="int", help="x", choices=(1, True)), "distinct int values"),
    (dict(keyword="degree", kind="int", help="x", default=2, choices=(1, 3)),
     r"default of FitOption 'degree' must be one of its choices \(1, 3\); got 2"),
])
def test_fit_option_refusals_name_the_field_and_value(kwargs, match):
    with pytest.raises(ValidationError, match=match):
        FitOption(**kwargs)


def test_a_family_refuses_a_keyword_twice_or_the_size():
    opt = FitOption("degree", "int", "d", 2, low=1, high=8)
    with pytest.raises(ValidationError, match="fit_options of Family 'pi-opt' must name each "
                                              "keyword once .*got 'degree'"):
        Family(**_GOOD, fit_options=(opt, opt))
    with pytest.raises(ValidationError, match="got 'n_operators'"):
        Family(**_GOOD, fit_options=(FitOption("n_operators", "int", "n"),))
    with pytest.raises(ValidationError, match="must be FitOption descriptors"):
        Family(**_GOOD, fit_options=({"keyword": "degree"},))


def test_one_option_name_has_one_kind_across_families(monkeypatch):
    """A family (a plugin's) offering --degree as another kind than pi-poly's int is
    refused by the registry; as an int with its own bounds and choices it is accepted, and
    the descriptors keep them (identify checks a value against the chosen family's)."""
    from hystcomp import model_registry

    monkeypatch.setattr(model_registry, "_REGISTERED", {})   # this process's registry, restored
    other = FitOption("degree", "float", "degree of something else", 3.0, low=1.0)
    with pytest.raises(ValidationError, match=r"fit option --degree of family 'pi-opt' .*must "
                                              r"be of the kind it is for 'hysteretic-"
                                              r"oscillator' .*'int'; got 'float'"):
        register_family(Family(**_GOOD, fit_options=(other,)))
    assert "pi-opt" not in families()
    mine = FitOption("degree", "int", "degree of something else", 4, choices=(2, 4, 6))
    register_family(Family(**_GOOD, fit_options=(mine,)))
    assert families()["pi-opt"].fit_options == (mine,) and mine.allowed == "2, 4 or 6"
    assert families()["pi-poly"].fit_options[0].allowed == "1<=x<=8"


def test_a_fit_option_spelled_like_identifys_own_option_is_refused(monkeypatch):
    @click.command()
    @click.option("--n-operators", "n_operators")
    @click.option("--stop")
    def command(**_):
        pass

    clash = FitOption("stop", "float", "when to stop")
    monkeypatch.setattr(identify_module, "FIT_OPTIONS", {"stop": [("pi-opt", clash)]})
    with pytest.raises(ValidationError, match="fit option --stop of family 'pi-opt' must not "
                                              "be an option of identify itself; got '--stop'"):
        identify_module._with_fit_options(command)
