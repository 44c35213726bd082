"""The kinds of FMU instance the master runs, each behind one interface (``base.FmuInstance``):

* ``fmi2_cs.Fmi2CoSimulation`` — FMI 2.0 Co-Simulation (``fmi2DoStep``);
* ``fmi3_cs.Fmi3CoSimulation`` — FMI 3.0 Co-Simulation (``fmi3DoStep``, early return);
* ``model_exchange.Fmi2ModelExchange``, ``model_exchange.Fmi3ModelExchange`` — Model Exchange, integrated by the
  master between communication points (``integrators``: CVode or scipy, with root finding on the FMU's event
  indicators).

``open_instance(spec, log)`` loads the FMU and picks the kind from its FMI version and the interface asked
for (``Instance.interface``; by default Co-Simulation where the FMU has it, else Model Exchange).
"""

from __future__ import annotations

from harness.cosim import fmu_cache
from harness.cosim.instances.base import FmuInstance, InstanceError
from harness.cosim.system import CO_SIMULATION, MODEL_EXCHANGE, Instance

__all__ = ["FmuInstance", "InstanceError", "open_instance", "chosen_interface"]


def chosen_interface(spec: Instance, fmu: fmu_cache.LoadedFmu) -> str:
    """The interface ``spec`` runs through: the one it names, else Co-Simulation where the FMU has it."""
    if spec.interface is not None:
        if spec.interface not in fmu.interfaces:
            raise InstanceError(f"instance {spec.name!r}: {fmu.path.name} has no {spec.interface} interface "
                                f"(it has: {', '.join(fmu.interfaces)})")
        return spec.interface
    return CO_SIMULATION if CO_SIMULATION in fmu.interfaces else MODEL_EXCHANGE


def open_instance(spec: Instance, log, profile: bool = False, options: dict | None = None) -> FmuInstance:
    """Load ``spec.fmu`` (once per process, ``fmu_cache``) and instantiate it as the kind it needs.
    ``options``: settings of Model Exchange instances (``model_exchange.IntegratorOptions`` fields)."""
    try:
        fmu = fmu_cache.load(spec.fmu)
    except fmu_cache.FmuLoadError as error:
        raise InstanceError(f"instance {spec.name!r}: {error}") from error
    interface = chosen_interface(spec, fmu)
    if interface == CO_SIMULATION:
        if fmu.fmi_version == "2.0":
            from harness.cosim.instances.fmi2_cs import Fmi2CoSimulation as kind
        else:
            from harness.cosim.instances.fmi3_cs import Fmi3CoSimulation as kind
        return kind(spec, fmu, log, profile)
    from harness.cosim.instances import model_exchange

    kind = model_exchange.Fmi2ModelExchange if fmu.fmi_version == "2.0" else model_exchange.Fmi3ModelExchange
    return kind(spec, fmu, log, profile, **(options or {}))
