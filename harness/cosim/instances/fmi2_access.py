"""Reading, writing and saving an FMI 2.0 instance (Co-Simulation or Model Exchange alike): ``Fmi2Access``.

The stepping loop reads and writes one variable or one batch at a time, thousands of times per run: each call
below fills ctypes arrays made once and calls the library's function directly, with FMPy's status check
(FMICallException above fmi2Warning).  With profiling on they go through FMPy's methods, which the profiler
times.
"""

from __future__ import annotations

import ctypes

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2Boolean, fmi2FMUstate, fmi2Integer, fmi2Real, fmi2String, fmi2ValueReference, fmi2Warning

from harness.cosim.instances.base import FmuInstance, InstanceError, slice_if_contiguous


class Fmi2Access(FmuInstance):
    fmi_version = "2.0"
    TYPES = ("Real", "Integer", "Enumeration", "Boolean", "String")
    FMI_CALLS = ("doStep", "getReal", "setReal", "getInteger", "setInteger", "getBoolean", "setBoolean",
                 "getFMUstate", "setFMUstate", "freeFMUstate", "getDerivatives", "getEventIndicators",
                 "setContinuousStates", "getContinuousStates", "setTime", "newDiscreteStates")

    _GET = {"Real": ("fmi2GetReal", fmi2Real), "Integer": ("fmi2GetInteger", fmi2Integer),
            "Enumeration": ("fmi2GetInteger", fmi2Integer), "Boolean": ("fmi2GetBoolean", fmi2Boolean),
            "String": ("fmi2GetString", fmi2String)}
    _SET = {"Real": ("fmi2SetReal", fmi2Real, float), "Integer": ("fmi2SetInteger", fmi2Integer, int),
            "Enumeration": ("fmi2SetInteger", fmi2Integer, int),
            "Boolean": ("fmi2SetBoolean", fmi2Boolean, lambda value: 1 if value else 0),
            "String": ("fmi2SetString", fmi2String, lambda value: str(value).encode("utf-8"))}

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.save_state, self.restore_state, self.free_state = self._make_state_calls()

    def _direct(self, function: str):
        call, component = self.slave._functions[function], self.slave.component

        def checked(*args):
            status = call(component, *args)
            if status > fmi2Warning:
                raise FMICallException(function=function, status=status)

        return checked

    def _typed_get(self, kind: str):
        """FMPy's method that reads a list of value references of one type (the profiled path)."""
        if kind not in self._GET:
            raise InstanceError(f"{self.name}: variables of type {kind} are not supported")
        return {"Real": self.slave.getReal, "Boolean": self.slave.getBoolean,
                "String": self.slave.getString}.get(kind, self.slave.getInteger)

    def reader(self, name: str):
        """A call without arguments that reads one variable (resolved once, for the stepping loop)."""
        v = self.variable(name)
        if v.type not in self._GET:
            raise InstanceError(f"{self.name}.{name}: type {v.type} is not supported")
        if self.profile:
            get, refs = self._typed_get(v.type), [v.valueReference]
            if v.type == "Boolean":
                return lambda: bool(get(refs)[0])
            if v.type == "String":  # FMPy's getString gives bytes
                return lambda: (get(refs)[0] or b"").decode("utf-8")
            return lambda: get(refs)[0]
        function, ctype = self._GET[v.type]
        call, ref, value = self._direct(function), (fmi2ValueReference * 1)(v.valueReference), (ctype * 1)()

        def read():
            call(ref, 1, value)
            return value[0]

        if v.type == "Boolean":
            return lambda: bool(read())
        if v.type == "String":  # the FMU owns the text only until its next call: copied at once
            return lambda: (read() or b"").decode("utf-8")
        return read

    def writer(self, name: str):
        v = self.variable(name)
        if v.type not in self._SET:
            raise InstanceError(f"{self.name}.{name}: type {v.type} is not supported")
        function, ctype, cast = self._SET[v.type]
        if self.profile:
            put = getattr(self.slave, "s" + function[5:])  # setReal, setInteger, setBoolean, setString
            refs = [v.valueReference]
            if v.type == "String":  # FMPy encodes it
                return lambda value: put(refs, [str(value)])
            return lambda value: put(refs, [cast(value)])
        call, component = self.slave._functions[function], self.slave.component
        ref, slot = (fmi2ValueReference * 1)(v.valueReference), (ctype * 1)()

        def write(value):
            slot[0] = cast(value)
            status = call(component, ref, 1, slot)
            if status > fmi2Warning:
                raise FMICallException(function=function, status=status)

        return write

    def _batch_reader(self, kind: str, refs: list[int]):
        if self.profile:
            get = self._typed_get(kind)
            if kind == "String":  # FMPy's getString gives bytes
                return lambda: [(text or b"").decode("utf-8") for text in get(refs)]
            return lambda: get(refs)
        function, ctype = self._GET[kind]
        call, n = self._direct(function), len(refs)
        references, values = (fmi2ValueReference * n)(*refs), (ctype * n)()

        def read():
            call(references, n, values)
            return values[:]

        if kind == "String":
            return lambda: [(text or b"").decode("utf-8") for text in read()]
        return read

    def _values_reader(self, positions):
        """A call that reads the observed variables at ``positions``, one FMI call per type, into ``values`` (in
        place: the master binds the list once) and returns it."""
        positions_of = self._positions_by_type(positions)
        values = self.values
        if self.profile:
            batches = [(self._batch_reader(kind, [self.observed[i].valueReference for i in positions]), positions)
                       for kind, positions in positions_of.items()]

            def read_profiled():
                for read, positions in batches:
                    for position, value in zip(positions, read()):
                        values[position] = value
                return values

            return read_profiled
        # The stepping loop's hottest path: one frame per instance, the library's functions called directly.
        component, direct = self.slave.component, []
        for kind, positions in positions_of.items():
            function, ctype = self._GET[kind]
            n = len(positions)
            direct.append((self.slave._functions[function], (fmi2ValueReference * n)(
                *[self.observed[i].valueReference for i in positions]), n, (ctype * n)(), function,
                positions if kind == "String" else slice_if_contiguous(positions), kind == "String"))

        def read_values():
            for call, references, n, array, function, where, is_text in direct:
                status = call(component, references, n, array)
                if status > fmi2Warning:
                    raise FMICallException(function=function, status=status)
                if where.__class__ is slice:
                    values[where] = array
                else:  # the FMU owns a text only until its next call: copied at once
                    for position, value in zip(where, array):
                        values[position] = (value or b"").decode("utf-8") if is_text else value
            return values

        return read_values

    def _make_state_calls(self):
        """fmi2GetFMUstate (returns the state), fmi2SetFMUstate and fmi2FreeFMUstate as direct calls."""
        if self.profile or not self.can_roll_back:
            return self.slave.getFMUstate, self.slave.setFMUstate, self.slave.freeFMUstate
        functions, component, byref = self.slave._functions, self.slave.component, ctypes.byref
        get, free = functions["fmi2GetFMUstate"], functions["fmi2FreeFMUstate"]

        def save():
            state = fmi2FMUstate()
            status = get(component, byref(state))
            if status > fmi2Warning:
                raise FMICallException(function="fmi2GetFMUstate", status=status)
            return state

        def release(state):
            status = free(component, byref(state))
            if status > fmi2Warning:
                raise FMICallException(function="fmi2FreeFMUstate", status=status)

        return save, self._direct("fmi2SetFMUstate"), release

    # --- initialization ---------------------------------------------------------------------------------

    def enter_initialization(self, start_time: float, stop_time: float, tolerance: float | None) -> None:
        self.slave.setupExperiment(tolerance=self.tolerance_for_the_fmu(tolerance), startTime=start_time,
                                   stopTime=stop_time)
        self.slave.enterInitializationMode()

    def exit_initialization(self) -> None:
        self.slave.exitInitializationMode()
