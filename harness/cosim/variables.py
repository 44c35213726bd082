"""What FMI lets a master do with a variable, for FMI 2.0 and 3.0 alike: which may be set before the run, which a
connection may set during it, which may be event indicators, and how a start value is converted to the
variable's type.

FMI 2.0 types: Real, Integer, Enumeration, Boolean, String.  FMI 3.0 types: Float32, Float64, Int8 ... UInt64,
Boolean, String, Binary, Enumeration (an Int64 on the wire).  Each belongs to one *family* — real, integer,
boolean, string, binary — which decides how values are compared, converted and recorded.
"""

from __future__ import annotations

import math

REAL, INTEGER, BOOLEAN, STRING, BINARY = "real", "integer", "boolean", "string", "binary"

FAMILY = {
    "Real": REAL, "Float64": REAL, "Float32": REAL,
    "Integer": INTEGER, "Enumeration": INTEGER,
    "Int8": INTEGER, "UInt8": INTEGER, "Int16": INTEGER, "UInt16": INTEGER,
    "Int32": INTEGER, "UInt32": INTEGER, "Int64": INTEGER, "UInt64": INTEGER,
    "Boolean": BOOLEAN, "String": STRING, "Binary": BINARY,
}

INTEGER_RANGES = {
    "Integer": (-2**31, 2**31 - 1), "Enumeration": (-2**63, 2**63 - 1),
    "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1), "UInt16": (0, 2**16 - 1),
    "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1), "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1),
}
FMI2_ENUMERATION_RANGE = INTEGER_RANGES["Integer"]  # an FMI 2.0 Enumeration is an fmi2Integer
FLOAT32_MAX = 3.4028234663852886e38

INDICATOR_FAMILIES = (REAL, INTEGER, BOOLEAN)  # what an event indicator may be
INDICATOR_TYPES = ("Real", "Integer", "Enumeration", "Boolean")  # their FMI 2.0 names, for messages


def family(kind: str) -> str | None:
    """The family of FMI type ``kind`` (None: a type the master does not handle, e.g. Clock)."""
    return FAMILY.get(kind)


def is_real(variable) -> bool:
    return FAMILY.get(variable.type) == REAL


def size(variable) -> int:
    """How many values the variable holds: 1 for a scalar, the product of its dimensions for an FMI 3.0 array."""
    count = 1
    for extent in getattr(variable, "shape", None) or ():
        count *= int(extent)
    return count


def is_array(variable) -> bool:
    return bool(getattr(variable, "dimensions", None))


def settable(variable) -> bool:
    """Whether FMI lets a master set ``variable`` before or during initialization: a parameter, structural
    parameter or input, or any variable with initial exact or approx, but never a constant, a calculated
    parameter or the independent variable."""
    if variable.variability == "constant" or variable.causality in ("calculatedParameter", "independent"):
        return False
    return variable.causality in ("parameter", "structuralParameter", "input") or variable.initial in ("exact",
                                                                                                      "approx")


def connectable(variable) -> bool:
    """Whether a connection may set ``variable`` between steps: an input, or a tunable parameter (FMI lets a
    master set nothing else after initialization)."""
    return variable.causality == "input" or (variable.causality == "parameter" and variable.variability == "tunable")


def article(word: str) -> str:
    return "an" if word[:1].lower() in "aeiou" else "a"


def allowed_values(kind: str, fmi_version: str = "2.0") -> str:
    """What a start value of FMI type ``kind`` may be, in words."""
    if kind in INTEGER_RANGES:
        low, high = integer_range(kind, fmi_version)
        return f"a whole number from {low} to {high}"
    return {REAL: "a finite number", BOOLEAN: "0, 1, true or false", STRING: "a text",
            BINARY: "bytes, or their hexadecimal digits"}.get(FAMILY.get(kind), "?")


def integer_range(kind: str, fmi_version: str = "2.0") -> tuple[int, int]:
    if kind == "Enumeration" and fmi_version.startswith("2"):
        return FMI2_ENUMERATION_RANGE
    return INTEGER_RANGES[kind]


def typed_start_value(kind: str, value, fmi_version: str = "2.0"):
    """``value`` as a start value of an FMI variable of type ``kind``, or None if it does not fit."""
    group = FAMILY.get(kind)
    if group == INTEGER:
        if isinstance(value, bool):
            return None
        try:
            number = value if isinstance(value, int) else float(value)
        except (TypeError, ValueError):
            return None
        if isinstance(number, float):
            if not (math.isfinite(number) and number.is_integer()):
                return None
            if isinstance(value, str) and value.strip().lstrip("+-").isdigit():
                number = int(value)  # exact beyond 2**53
        number = int(number)
        low, high = integer_range(kind, fmi_version)
        return number if low <= number <= high else None
    if group == BOOLEAN:
        if isinstance(value, str):
            return {"true": True, "false": False, "1": True, "0": False}.get(value.strip().lower())
        if isinstance(value, (bool, int, float)) and value in (0, 1):
            return bool(value)
        return None
    if group == STRING:
        return value if isinstance(value, str) else None
    if group == BINARY:
        if isinstance(value, (bytes, bytearray)):
            return bytes(value)
        if isinstance(value, str):
            try:
                return bytes.fromhex(value)
            except ValueError:
                return None
        return None
    if group == REAL:
        if isinstance(value, bool):
            return None
        try:
            number = float(value)
        except (TypeError, ValueError):
            return None
        if not math.isfinite(number) or (kind == "Float32" and abs(number) > FLOAT32_MAX):
            return None
        return number
    return value
