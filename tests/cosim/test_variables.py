"""What a master may do with a variable (``harness.cosim.variables``), on literal descriptions: which may be set
before the run or connected during it, how a start value is converted to the variable's type or refused, and the
words the messages use for what is allowed."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from harness.cosim import variables
from harness.cosim.variables import allowed_values, typed_start_value


def var(causality="local", variability="continuous", initial=None, kind="Real", shape=None):
    return SimpleNamespace(causality=causality, variability=variability, initial=initial, type=kind, shape=shape,
                           dimensions=[object()] * len(shape) if shape else [])


@pytest.mark.parametrize(("kind", "family"), [
    ("Real", "real"), ("Float64", "real"), ("Float32", "real"), ("Integer", "integer"), ("Enumeration", "integer"),
    ("Int8", "integer"), ("UInt64", "integer"), ("Boolean", "boolean"), ("String", "string"), ("Binary", "binary"),
    ("Clock", None),
])
def test_every_fmi_type_belongs_to_its_family(kind, family):
    assert variables.family(kind) == family
    assert variables.is_real(var(kind=kind)) == (family == "real")


def test_an_array_holds_the_product_of_its_dimensions():
    assert variables.size(var()) == 1 and not variables.is_array(var())
    assert variables.size(var(shape=(2, 3))) == 6 and variables.is_array(var(shape=(2, 3)))
    assert variables.size(var(shape=(4,))) == 4


@pytest.mark.parametrize(("description", "settable", "connectable"), [
    (var("parameter", "fixed"), True, False),
    (var("parameter", "tunable"), True, True),
    (var("structuralParameter", "fixed"), True, False),
    (var("input"), True, True),
    (var("output", initial="exact"), True, False),
    (var("local", initial="approx"), True, False),
    (var("output", initial="calculated"), False, False),
    (var("local"), False, False),
    (var("parameter", "constant"), False, False),
    (var("output", "constant", initial="exact"), False, False),
    (var("calculatedParameter", "fixed"), False, False),
    (var("calculatedParameter", "tunable", initial="approx"), False, False),
    (var("independent", initial="exact"), False, False),
])
def test_what_fmi_lets_a_master_set_before_and_during_the_run(description, settable, connectable):
    assert variables.settable(description) is settable
    assert variables.connectable(description) is connectable


def test_the_article_follows_the_first_letter():
    assert [variables.article(w) for w in ("input", "Enumeration", "output", "Real", "String")] == [
        "an", "an", "an", "a", "a"]


@pytest.mark.parametrize(("kind", "version", "words"), [
    ("Integer", "2.0", "a whole number from -2147483648 to 2147483647"),
    ("Enumeration", "2.0", "a whole number from -2147483648 to 2147483647"),  # an fmi2Integer
    ("Enumeration", "3.0", "a whole number from -9223372036854775808 to 9223372036854775807"),  # an Int64
    ("UInt8", "3.0", "a whole number from 0 to 255"),
    ("Int16", "3.0", "a whole number from -32768 to 32767"),
    ("UInt64", "3.0", "a whole number from 0 to 18446744073709551615"),
    ("Real", "2.0", "a finite number"), ("Float32", "3.0", "a finite number"),
    ("Boolean", "2.0", "0, 1, true or false"), ("String", "2.0", "a text"),
    ("Binary", "3.0", "bytes, or their hexadecimal digits"), ("Clock", "3.0", "?"),
])
def test_allowed_start_values_in_words(kind, version, words):
    assert allowed_values(kind, version) == words


@pytest.mark.parametrize(("kind", "value", "expected"), [
    # integers: whole numbers in the type's range, as numbers or text; exact beyond 2**53 from text
    ("Integer", 7, 7), ("Integer", "7", 7), ("Integer", " -7 ", -7), ("Integer", "+7", 7), ("Integer", 7.0, 7),
    ("Integer", "7.0", 7), ("Integer", "1e3", 1000), ("Integer", 2**31 - 1, 2**31 - 1), ("Integer", -2**31, -2**31),
    ("Integer", 2**31, None), ("Integer", -2**31 - 1, None), ("Integer", "7.5", None), ("Integer", "seven", None),
    ("Integer", None, None), ("Integer", math.inf, None), ("Integer", False, None),
    ("Int64", "9007199254740993", 9007199254740993), ("Int64", 2**63 - 1, 2**63 - 1), ("Int64", 2**63, None),
    ("UInt64", "18446744073709551615", 2**64 - 1), ("UInt8", 255, 255), ("UInt8", 256, None), ("UInt8", -1, None),
    ("Int8", -128, -128), ("Int8", -129, None),
    # booleans: 0, 1, true, false (any case, spaces around)
    ("Boolean", True, True), ("Boolean", 0, False), ("Boolean", 1.0, True), ("Boolean", " TRUE ", True),
    ("Boolean", "0", False), ("Boolean", "1", True), ("Boolean", "2", None), ("Boolean", -1, None),
    ("Boolean", None, None), ("Boolean", [1], None),
    # text and bytes
    ("String", "a b", "a b"), ("String", "", ""), ("String", 3, None),
    ("Binary", b"\x01\x02", b"\x01\x02"), ("Binary", bytearray(b"\xff"), b"\xff"), ("Binary", "0aFF", b"\x0a\xff"),
    ("Binary", "0g", None), ("Binary", 10, None),
    # reals: finite, and within a Float32's range for one
    ("Real", 2, 2.0), ("Real", "-1.5e-3", -1.5e-3), ("Real", "nan", None), ("Real", "-inf", None),
    ("Real", "x", None), ("Real", None, None), ("Real", False, None),
    ("Float32", 3.4028234663852886e38, 3.4028234663852886e38), ("Float32", -3.4028234663852886e38,
                                                                -3.4028234663852886e38),
    ("Float32", 3.5e38, None), ("Float32", -3.5e38, None), ("Float64", 3.5e38, 3.5e38),
])
def test_start_values_are_converted_to_the_variables_type_or_refused(kind, value, expected):
    converted = typed_start_value(kind, value)
    assert converted == expected and type(converted) is type(expected)


def test_an_fmi2_enumeration_is_a_32_bit_integer_and_an_fmi3_one_a_64_bit_integer():
    assert typed_start_value("Enumeration", 2**31, "2.0") is None
    assert typed_start_value("Enumeration", 2**31 - 1, "2.0") == 2**31 - 1
    assert typed_start_value("Enumeration", 2**31, "3.0") == 2**31
    assert typed_start_value("Enumeration", 2**63, "3.0") is None


def test_a_type_the_master_does_not_convert_keeps_its_value():
    marker = object()
    assert typed_start_value("Clock", marker) is marker


@pytest.mark.parametrize(("kind", "bits", "signed"), [
    ("Int8", 8, True), ("UInt8", 8, False), ("Int16", 16, True), ("UInt16", 16, False), ("Int32", 32, True),
    ("UInt32", 32, False), ("Int64", 64, True), ("UInt64", 64, False), ("Integer", 32, True),
])
def test_every_integer_type_takes_exactly_the_values_of_its_bits(kind, bits, signed):
    """The range written out from the bits: -2**(bits-1) .. 2**(bits-1) - 1 signed, 0 .. 2**bits - 1 unsigned;
    both ends are taken, one beyond either end is refused, and the message says the same range."""
    low, high = (-2**(bits - 1), 2**(bits - 1) - 1) if signed else (0, 2**bits - 1)
    version = "2.0" if kind == "Integer" else "3.0"
    assert [typed_start_value(kind, value, version) for value in (low, high, low - 1, high + 1)] == [
        low, high, None, None]
    assert allowed_values(kind, version) == f"a whole number from {low} to {high}"
