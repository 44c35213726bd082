"""Reading, writing and saving an FMI 3.0 instance (Co-Simulation or Model Exchange alike): ``Fmi3Access``.

Every FMI 3.0 type a master can exchange: Float32, Float64, Int8 ... UInt64, Boolean, String, Binary and
Enumeration (an Int64 on the wire); arrays (a variable with ``<Dimension>``s) as tuples of their elements in
``values`` (row-major, as FMI 3.0 serializes them), recorded one column per element.  Strings are decoded as
UTF-8 (bytes that are not UTF-8 are replaced), Binaries are ``bytes``.  Each batch read is one FMI call per
type, into ctypes arrays made once, calling the library's functions directly with FMPy's status rule
(FMICallException above fmi3Warning).
"""

from __future__ import annotations

import ctypes
import time

from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import (
    fmi3Binary,
    fmi3Boolean,
    fmi3Float32,
    fmi3Float64,
    fmi3FMUState,
    fmi3Int8,
    fmi3Int16,
    fmi3Int32,
    fmi3Int64,
    fmi3String,
    fmi3UInt8,
    fmi3UInt16,
    fmi3UInt32,
    fmi3UInt64,
    fmi3ValueReference,
    fmi3Warning,
)

from harness.cosim import variables
from harness.cosim.instances.base import FmuInstance, InstanceError, slice_if_contiguous

# type -> (the name its fmi3Get/fmi3Set functions carry, ctype, cast of a value to set)
WIRE = {
    "Float64": ("Float64", fmi3Float64, float), "Float32": ("Float32", fmi3Float32, float),
    "Int8": ("Int8", fmi3Int8, int), "UInt8": ("UInt8", fmi3UInt8, int),
    "Int16": ("Int16", fmi3Int16, int), "UInt16": ("UInt16", fmi3UInt16, int),
    "Int32": ("Int32", fmi3Int32, int), "UInt32": ("UInt32", fmi3UInt32, int),
    "Int64": ("Int64", fmi3Int64, int), "UInt64": ("UInt64", fmi3UInt64, int),
    "Enumeration": ("Int64", fmi3Int64, int),
    "Boolean": ("Boolean", fmi3Boolean, bool),
    "String": ("String", fmi3String, lambda value: str(value).encode("utf-8")),
    "Binary": ("Binary", fmi3Binary, bytes),
}


def _text(value) -> str:
    return (value or b"").decode("utf-8", "replace")


class Fmi3Access(FmuInstance):
    fmi_version = "3.0"
    TYPES = tuple(WIRE)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.save_state, self.restore_state, self.free_state = self._make_state_calls()

    def _function(self, name: str):
        """The library's function ``name``, timed when profiling."""
        call = self.slave._functions[name]
        if not self.profile:
            return call

        def timed(*args):
            self.fmu_calls += 1
            started = time.perf_counter()
            try:
                return call(*args)
            finally:
                self.fmu_seconds += time.perf_counter() - started

        return timed

    # --- reading and writing ----------------------------------------------------------------------------

    def _getter(self, kind: str, refs: list[int], sizes: list[int]):
        """A call that reads the variables ``refs`` (holding ``sizes`` values each) of type ``kind`` and returns
        the flat list of their values."""
        if kind not in WIRE:
            raise InstanceError(f"{self.name}: variables of type {kind} are not supported")
        wire, ctype, _ = WIRE[kind]
        function = f"fmi3Get{wire}"
        call, component = self._function(function), self.slave.component
        n, total = len(refs), sum(sizes)
        references, values = (fmi3ValueReference * n)(*refs), (ctype * total)()
        if kind == "Binary":
            lengths = (ctypes.c_size_t * total)()

            def read_binary():
                status = call(component, references, n, lengths, values, total)
                if status > fmi3Warning:
                    raise FMICallException(function=function, status=status)
                return [ctypes.string_at(values[i], lengths[i]) if lengths[i] else b"" for i in range(total)]

            return read_binary

        def read():
            status = call(component, references, n, values, total)
            if status > fmi3Warning:
                raise FMICallException(function=function, status=status)
            return values[:]

        if kind == "String":  # the FMU owns the texts only until its next call: copied at once
            return lambda: [_text(text) for text in read()]
        return read

    def reader(self, name: str):
        """A call without arguments that reads one variable (a tuple for an array)."""
        v = self.variable(name)
        count = variables.size(v)
        read = self._getter(v.type, [v.valueReference], [count])
        if variables.is_array(v):
            return lambda: tuple(read())
        return lambda: read()[0]

    def writer(self, name: str):
        """A call that sets one variable (an array from a sequence of its elements)."""
        v = self.variable(name)
        if v.type not in WIRE:
            raise InstanceError(f"{self.name}.{name}: type {v.type} is not supported")
        wire, ctype, cast = WIRE[v.type]
        function = f"fmi3Set{wire}"
        call, component = self._function(function), self.slave.component
        count, array = variables.size(v), variables.is_array(v)
        ref, slots = (fmi3ValueReference * 1)(v.valueReference), (ctype * count)()
        if v.type == "Binary":
            lengths = (ctypes.c_size_t * count)()
            keep = []  # the buffers must outlive the call

            def write_binary(value):
                elements = list(value) if array else [value]
                keep[:] = [bytes(element) for element in elements]
                for i, data in enumerate(keep):
                    lengths[i] = len(data)
                    slots[i] = ctypes.cast(ctypes.c_char_p(data), fmi3Binary)
                status = call(component, ref, 1, lengths, slots, count)
                if status > fmi3Warning:
                    raise FMICallException(function=function, status=status)

            return write_binary

        def write(value):
            if array:
                elements = list(value)
                if len(elements) != count:
                    raise InstanceError(f"{self.name}.{name} holds {count} values, not {len(elements)}")
                for i, element in enumerate(elements):
                    slots[i] = cast(element)
            else:
                slots[0] = cast(value)
            status = call(component, ref, 1, slots, count)
            if status > fmi3Warning:
                raise FMICallException(function=function, status=status)

        return write

    def _values_reader(self, positions):
        """A call that reads the observed variables at ``positions``, one FMI call per type, into ``values`` (in
        place: the master binds the list once) and returns it."""
        positions_of = self._positions_by_type(positions)
        values = self.values
        batches = []
        for kind, where in positions_of.items():
            observed = [self.observed[i] for i in where]
            sizes = [variables.size(v) for v in observed]
            read = self._getter(kind, [v.valueReference for v in observed], sizes)
            if any(variables.is_array(v) for v in observed):
                spans, offset = [], 0
                for position, v, count in zip(where, observed, sizes):
                    spans.append((position, offset, count, variables.is_array(v)))
                    offset += count
                batches.append((read, None, spans))
            else:
                batches.append((read, slice_if_contiguous(where), None))

        def read_values():
            for read, where, spans in batches:
                got = read()
                if spans is not None:
                    for position, offset, count, array in spans:
                        values[position] = tuple(got[offset:offset + count]) if array else got[offset]
                elif where.__class__ is slice:
                    values[where] = got
                else:
                    for position, value in zip(where, got):
                        values[position] = value
            return values

        return read_values

    # --- state ------------------------------------------------------------------------------------------

    def _make_state_calls(self):
        """fmi3GetFMUState (returns the state), fmi3SetFMUState and fmi3FreeFMUState as direct calls."""
        if not self.can_roll_back:
            def refuse(*_):
                raise InstanceError(f"{self.name} cannot get and set its state (canGetAndSetFMUState=false)")

            return refuse, refuse, refuse
        component, byref = self.slave.component, ctypes.byref
        get, put, free = (self._function(f"fmi3{verb}FMUState") for verb in ("Get", "Set", "Free"))

        def save():
            state = fmi3FMUState()
            status = get(component, byref(state))
            if status > fmi3Warning:
                raise FMICallException(function="fmi3GetFMUState", status=status)
            return state

        def restore(state):
            status = put(component, state)
            if status > fmi3Warning:
                raise FMICallException(function="fmi3SetFMUState", status=status)

        def release(state):
            status = free(component, byref(state))
            if status > fmi3Warning:
                raise FMICallException(function="fmi3FreeFMUState", status=status)

        return save, restore, release

    # --- initialization ---------------------------------------------------------------------------------

    def enter_initialization(self, start_time: float, stop_time: float, tolerance: float | None) -> None:
        self.slave.enterInitializationMode(tolerance=self.tolerance_for_the_fmu(tolerance), startTime=start_time,
                                           stopTime=stop_time)

    def exit_initialization(self) -> None:
        self.slave.exitInitializationMode()
