"""Closed-loop simulation of CDPR control (thesis ch. 4–5): plant, controllers, architectures.

    from simulation import scenarios, statistics
    rec = scenarios.romp_pick_and_place("PC2", "SML", "MPM2")       # 60 s, ≈ 5× real time
    statistics.summary(rec)                                        # RMS/STD/MAX |e_q|, e_z
    rec = scenarios.rowc_jet("intermediate", 0.9)                  # TC2-PD under the 30 N jet
    rec, fig = scenarios.emergency_stop("soft")                    # §5.3

Building blocks: :class:`simulation.simulator.Simulator` (the plant),
:mod:`simulation.controllers` (PD, SML), :class:`simulation.architectures.Architecture`
(PC1/PC2/PC2+/PC3/PCE/TC2), :mod:`simulation.sources` (TensionSource: in-process solver) and
:class:`simulation.loop.StreamSource` (the service's websocket stream through cdpr_client),
:func:`simulation.loop.run` (the loop) and :func:`simulation.scenarios.demo` (``cdpr demo``).
See docs/simulation.md for the model, the assumptions and the deviations from the thesis.
This package sits beside the service: it imports models, solvers and (for the stream only)
cdpr_client; nothing below it imports it.
"""

__all__ = [
    "architectures",
    "controllers",
    "loop",
    "motors",
    "plots",
    "scenarios",
    "simulator",
    "sources",
    "statistics",
]
