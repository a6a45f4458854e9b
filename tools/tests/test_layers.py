"""The house's shape over src/ (tools/check_layers.py, which reads every `crate::` and `super::`
path outside tests): no two modules import each other, directly or round a longer cycle; no
stage imports a later layer; no file is over 450 lines outside its tests, no function over 100."""

import check_layers


def test_the_checker_sees_a_cycle_and_a_path_in_a_use_group():
    text = ["use crate::{a::b, c::{d, e::F}};", "fn f() { crate::g::h(); super::k::m(); }"]
    paths = check_layers.crate_paths(text, "x::y")
    assert ["a", "b"] in paths and ["c", "d"] in paths and ["c", "e", "F"] in paths
    assert ["g", "h"] in paths and ["x", "k", "m"] in paths
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert check_layers.cycles(edges) == [["a", "b", "c"]]


def test_tests_are_left_out_of_the_code():
    text = "fn a() {}\n#[cfg(test)]\nmod tests {\n    use crate::z;\n}\nfn b() {}"
    assert check_layers.test_mask(text) == [False, True, True, True, True, False]


def test_no_module_cycle_and_no_stage_imports_a_later_one():
    found = [p for p in check_layers.problems() if p.startswith(("cycle", "layer"))]
    assert found == []


def test_no_file_over_450_lines_and_no_function_over_100():
    found = [p for p in check_layers.problems() if p.startswith("size")]
    assert found == []


def test_the_checker_measures_a_function_by_its_braces():
    code = ["fn short() {", "    let a = 1;", "}", "pub(crate) fn long() {"] + ["    x();"] * 100 + ["}"]
    assert check_layers.long_functions(code) == [("long", 4, 102)]
