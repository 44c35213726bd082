"""The generic FMI 2.0 co-simulation engine: it knows nothing of the approach-and-touch application.

* ``master`` — the event-locating master (``Master``, ``System`` and its parts, ``SimulationResult``);
* ``events`` — zero-crossing detection and bracketed event location, as small pure functions;
* ``delay`` — a master whose chosen connections deliver their values late (a transport delay);
* ``fmu_cache`` — one loaded library per FMU file per process, instances reused with fmi2Reset;
* ``fmi_log`` — the FMUs' log messages, per instance;
* ``archive`` — untrusted zip archives (FMUs, SSPs) unpacked safely;
* ``ssp`` — a ``System`` as an SSP 1.0 file, and SSP files read into a ``System``;
* ``connections`` — checks on connections before a run: one source per input, types, units;
* ``experiment`` — start, stop and step from the command line or the DefaultExperiment, and where each came from;
* ``progress`` — the progress line of a long run (the master's ``progress`` hook);
* ``sweep`` — parameter sweeps over many co-simulations (process pool or Dask), the outcome table;
* ``sweep_outcomes``, ``sweep_map``, ``sweep_cli`` — the outcome columns a user names, maps of any sweep, and
  ``python -m harness.cosim sweep``;
* ``compare`` — a result against a reference trace: tubes around the signals, event times;
* ``results_io``, ``outputs``, ``plots`` — CSV (FMI cross-check layout), units, statistics JSON, atomic
  writes, a generic figure;
* ``system_cli``, ``cli_util`` — the command-line description of any system (``--fmu``, ``--connect``,
  ``--event``, ...), and ``python -m harness.cosim simulate`` for any system (``simulate_cli``).
"""
