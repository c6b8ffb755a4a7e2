"""The schema loader (monitor/config.py) on small dataclasses made for the test (written
against the survivors of `.ci/mutation monitor/config.py`).

The dataclasses are built inside a fixture: `param` runs when a class is defined, and mutmut
credits a test only with the code it runs. No ``from __future__ import annotations``: the
loader reads the annotations as types, and these classes are local to the fixture.
"""

import dataclasses
from dataclasses import dataclass, field

import pytest
from mlicut.monitor import InputError
from mlicut.monitor.config import (
    check_fields,
    construct,
    dump,
    file_fields,
    file_key,
    load,
    load_fields,
    param,
    read_toml,
    violation,
)


@pytest.fixture
def schema():
    @dataclass(frozen=True)
    class Inner:
        k: float = param(1.0, unit="N/m", gt=0.0)
        tag: str = param("a", choices=("a", "b"))

        def __post_init__(self) -> None:
            check_fields(self)

    @dataclass(frozen=True)
    class Outer:
        speed: float = param(unit="m/s", lo=0.0, hi=2.0, key="v")
        n: int = param(3, lo=1)
        flag: bool = param(False)
        name: str | None = param(None)
        vec: tuple[float, float] = param((0.0, 1.0), unit="m", lo=-5.0, lt=5.0)
        many: tuple[Inner, ...] = param(())
        inner: Inner = param(default_factory=Inner)
        extra: dict = param(default_factory=dict, schema=Inner)
        const: float = param(7.0, file=False)
        derived: float = field(init=False, default=0.0)

        def __post_init__(self) -> None:
            check_fields(self)
            if self.n == 13:
                raise ValueError("Outer.n must not be 13")

    return Outer, Inner


def test_param_metadata_keeps_only_what_was_given(schema):
    Outer, _ = schema
    f = {x.name: x for x in dataclasses.fields(Outer)}
    assert dict(f["speed"].metadata) == {"unit": "m/s", "lo": 0.0, "hi": 2.0, "key": "v"}
    assert dict(f["n"].metadata) == {"lo": 1}
    assert dict(f["flag"].metadata) == {}
    assert dict(f["const"].metadata) == {"file": False}
    assert dict(f["vec"].metadata) == {"unit": "m", "lo": -5.0, "lt": 5.0}
    assert f["extra"].metadata["schema"].__name__ == "Inner"
    assert f["speed"].default is dataclasses.MISSING and f["n"].default == 3
    assert f["inner"].default is dataclasses.MISSING and f["inner"].default_factory is not None
    assert [file_key(x) for x in file_fields(Outer)] == [
        "v", "n", "flag", "name", "vec", "many", "inner", "extra"]
    m = param(lt=1.0, gt=0.0, choices=("x",)).metadata
    assert dict(m) == {"gt": 0.0, "lt": 1.0, "choices": ("x",)}


@pytest.mark.parametrize(("meta", "value", "why"), [
    ({"lo": 0.0}, -1e-9, "must be >= 0.0"), ({"lo": 0.0}, 0.0, None),
    ({"hi": 2.0}, 2.5, "must be <= 2.0"), ({"hi": 2.0}, 2.0, None),
    ({"gt": 0.0}, 0.0, "must be > 0.0"), ({"gt": 0.0}, 1e-300, None),
    ({"lt": 5.0}, 5.0, "must be < 5.0"), ({"lt": 5.0}, 4.999, None),
    ({"lo": 0.0}, float("nan"), "must be finite"), ({}, float("inf"), "must be finite"),
    ({"choices": ("a", "b")}, "c", "must be one of a, b"), ({"choices": ("a", "b")}, "b", None),
    ({"lo": 5}, True, None), ({"lo": 5}, "text", None), ({"lo": 1}, 0, "must be >= 1"),
])
def test_violation(meta, value, why):
    assert violation(meta, value) == why


def test_check_fields_names_class_field_and_value(schema):
    Outer, Inner = schema
    with pytest.raises(ValueError, match=r"^Outer\.speed must be <= 2\.0, got 3\.0$"):
        Outer(speed=3.0)
    with pytest.raises(ValueError, match=r"^Outer\.vec must be < 5\.0, got \(1\.0, 5\.0\)$"):
        Outer(speed=1.0, vec=(1.0, 5.0))
    with pytest.raises(ValueError, match=r"^Outer\.vec must be a number, got \(1\.0, 'x'\)$"):
        Outer(speed=1.0, vec=(1.0, "x"))
    with pytest.raises(ValueError, match=r"^Outer\.n must be a number, got True$"):
        Outer(speed=1.0, n=True)
    with pytest.raises(ValueError, match=r"^Inner\.tag must be one of a, b, got 'c'$"):
        Inner(tag="c")
    Outer(speed=0.0, name=None, vec=(-5.0, 4.0))  # None and the bounds themselves pass
    Outer(speed=1.0, many=(Inner(), Inner()))  # unbounded tuples are not checked per element


def test_load_reads_keys_types_nested_tables_and_arrays(schema):
    Outer, Inner = schema
    o = load(Outer, {"v": 1, "n": 2, "flag": True, "name": "x", "vec": [1, 2],
                     "many": [{"k": 2.0}, {"tag": "b"}], "inner": {"k": 3},
                     "extra": {"k": 4.0}})
    assert o.speed == 1.0 and type(o.speed) is float and o.n == 2 and type(o.n) is int
    assert o.flag is True and o.name == "x" and o.vec == (1.0, 2.0) and type(o.vec[0]) is float
    assert o.many == (Inner(k=2.0), Inner(tag="b")) and o.inner == Inner(k=3.0)
    assert o.extra == {"k": 4.0} and o.const == 7.0
    # With a base, missing keys keep the base's values, nested tables override the base's.
    base = Outer(speed=0.5, inner=Inner(k=9.0, tag="b"))
    o2 = load(Outer, {"inner": {"k": 2.0}}, base=base)
    assert o2.speed == 0.5 and o2.inner == Inner(k=2.0, tag="b")
    assert load(Outer, {"v": 1.0, "name": None}).name is None


@pytest.mark.parametrize(("table", "message"), [
    ({}, "f.toml: 'cut.v': missing"),
    ({"v": 1.0, "speed": 1.0}, "f.toml: 'cut.speed': unknown key (known: v, n, flag, name, vec, "
                               "many, inner, extra)"),
    ({"v": 1.0, "const": 1.0}, "f.toml: 'cut.const': unknown key"),
    ({"v": "fast"}, "f.toml: 'cut.v': must be a number, got 'fast'"),
    ({"v": True}, "f.toml: 'cut.v': must be a number, got True"),
    ({"v": 3.0}, "f.toml: 'cut.v': must be <= 2.0, got 3.0"),
    ({"v": 1.0, "n": 2.0}, "f.toml: 'cut.n': must be an integer, got 2.0"),
    ({"v": 1.0, "n": True}, "f.toml: 'cut.n': must be an integer, got True"),
    ({"v": 1.0, "n": 0}, "f.toml: 'cut.n': must be >= 1, got 0"),
    ({"v": 1.0, "flag": 1}, "f.toml: 'cut.flag': must be true or false, got 1"),
    ({"v": 1.0, "name": 5}, "f.toml: 'cut.name': must be a string, got 5"),
    ({"v": 1.0, "vec": 1.0}, "f.toml: 'cut.vec': must be an array"),
    ({"v": 1.0, "vec": [1.0]}, "f.toml: 'cut.vec': must be an array of 2 numbers (m)"),
    ({"v": 1.0, "vec": [1.0, 6.0]}, "f.toml: 'cut.vec': must be < 5.0, got 6.0"),
    ({"v": 1.0, "many": [{"k": 1.0}, {"k": 0.0}]}, "f.toml: 'cut.many[2].k': must be > 0.0"),
    ({"v": 1.0, "many": [{"tag": "z"}]},
     "f.toml: 'cut.many[1].tag': must be one of a, b; got 'z'"),
    ({"v": 1.0, "many": [3]}, "f.toml: 'cut.many[1]': must be a table"),
    ({"v": 1.0, "inner": 2}, "f.toml: 'cut.inner': must be a table"),
    ({"v": 1.0, "extra": {"q": 1}}, "f.toml: 'cut.extra.q': unknown key (known: k, tag)"),
    ({"v": 1.0, "extra": 1}, "f.toml: 'cut.extra': must be a table"),
    ({"v": 1.0, "n": 13}, "f.toml: 'cut': Outer.n must not be 13"),
])
def test_load_errors_name_the_file_and_the_key(schema, table, message):
    Outer, _ = schema
    with pytest.raises(InputError) as e:
        load(Outer, table, source="f.toml", name="cut")
    assert str(e.value).startswith(message)


def test_errors_at_a_files_top_level(schema):
    Outer, _ = schema
    with pytest.raises(InputError) as e:
        load(Outer, {"v": 1.0, "n": 13}, source="f.toml")
    assert str(e.value) == "f.toml: 'n': Outer.n must not be 13" and e.value.field == "n"
    with pytest.raises(InputError) as e:
        load(Outer, [1, 2], source="f.toml")
    assert str(e.value) == "f.toml: must be a table" and e.value.field is None
    with pytest.raises(InputError) as e:
        load(Outer, {"x": 1}, source="f.toml", unknown="unknown field")
    assert str(e.value).startswith("f.toml: 'x': unknown field (known: v,")


def test_load_fields_only_and_exclude_and_construct(schema):
    Outer, Inner = schema
    assert load_fields(Outer, {"n": 2}, only=["n", "flag"]) == {"n": 2}
    with pytest.raises(InputError, match=r"'flag': unknown key \(known: n\)"):
        load_fields(Outer, {"flag": True}, only=["n", "flag"], exclude=["flag"])
    assert load_fields(Outer, {}, base=Outer(speed=1.0)) == {}  # no "missing" with a base
    with pytest.raises(InputError, match="missing"):
        load_fields(Outer, {})
    o = construct(Outer, {"speed": 1.0})
    assert o == Outer(speed=1.0)
    assert construct(Outer, {"n": 4}, base=o) == Outer(speed=1.0, n=4)
    with pytest.raises(InputError) as e:
        construct(Outer, {"speed": 1.0, "n": 13}, source="s")
    assert e.value.field == "n" and e.value.path == "s"
    with pytest.raises(InputError) as e:
        construct(Outer, {"speed": 1.0, "n": 13}, name="tbl")
    assert e.value.field == "tbl"
    with pytest.raises(InputError) as e:
        construct(Inner, {"tag": "q"})  # the message names a field: its own
    assert e.value.field == "tag"


def test_dump_is_the_inverse_of_load(schema):
    Outer, Inner = schema
    o = Outer(speed=1.5, name=None, many=(Inner(k=2.0),), extra={"k": 3.0, "tag": None})
    d = dump(o)
    assert d == {"v": 1.5, "n": 3, "flag": False, "vec": [0.0, 1.0],
                 "many": [{"k": 2.0, "tag": "a"}], "inner": {"k": 1.0, "tag": "a"},
                 "extra": {"k": 3.0}}
    assert load(Outer, d) == dataclasses.replace(o, extra={"k": 3.0})


def test_read_toml_errors(tmp_path):
    good = tmp_path / "a.toml"
    good.write_text("x = 1\n[t]\ny = 'z'\n", encoding="utf-8")
    assert read_toml(good) == {"x": 1, "t": {"y": "z"}}
    assert read_toml(str(good)) == {"x": 1, "t": {"y": "z"}}
    bad = tmp_path / "b.toml"
    bad.write_bytes(b"x = \xff\n")
    with pytest.raises(InputError, match="not UTF-8 text"):
        read_toml(bad)
    bad.write_text("x = = 1\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"b\.toml: not valid TOML \(invalid TOML: "):
        read_toml(bad)
    with pytest.raises(InputError, match=r"missing\.toml: cannot read file: No such file"):
        read_toml(tmp_path / "missing.toml")


def test_each_single_bound_applies_to_every_element_of_a_vector():
    @dataclass(frozen=True)
    class Vectors:
        skipped: float = field(init=False, default=0.0)  # not an init field: never checked
        lo: tuple[float, float] = param((0.0, 0.0), lo=0.0)
        hi: tuple[float, float] = param((0.0, 0.0), hi=1.0)
        gt: tuple[float, float] = param((1.0, 1.0), gt=0.0)
        lt: tuple[float, float] = param((0.0, 0.0), lt=1.0)

        def __post_init__(self) -> None:
            check_fields(self)

    Vectors()
    for name, bad in (("lo", (0.0, -1.0)), ("hi", (0.0, 2.0)), ("gt", (1.0, 0.0)),
                      ("lt", (0.0, 1.0))):
        with pytest.raises(ValueError, match=rf"^Vectors\.{name} must be "):
            Vectors(**{name: bad})


def test_free_tables_fixed_arrays_without_a_unit_and_unknown_types():
    @dataclass(frozen=True)
    class Misc:
        free: dict = param(default_factory=dict)
        pair: tuple[int, int] = param((1, 2))
        bag: set = param(default_factory=set)

    assert load(Misc, {"free": {"anything": [1, "x"]}}).free == {"anything": [1, "x"]}
    with pytest.raises(InputError) as e:
        load(Misc, {"pair": [1]}, source="m.toml")
    assert str(e.value) == "m.toml: 'pair': must be an array of 2 numbers"
    assert load(Misc, {"pair": [3, 4]}).pair == (3, 4)
    with pytest.raises(TypeError, match=r"^bag: cannot load a field of type <class 'set'>$"):
        load(Misc, {"bag": [1]})


def test_read_toml_not_utf8_names_the_file(tmp_path):
    bad = tmp_path / "b.toml"
    bad.write_bytes(b"x = \xff\n")
    with pytest.raises(InputError) as e:
        read_toml(bad)
    assert str(e.value) == f"{bad}: not UTF-8 text (TOML files must be UTF-8)"
