"""The FMU sources, package data of ``comanip``: never imported, built into FMUs by ``comanip build``.

The pythonfmu slave scripts (``comanip_plant.py``, ``comanip_human.py``, ``comanip_controller.py``,
``comanip_bridge.py``), the FMI face they share (``comanip_fmu_support.py``) and the FMI shim's C
source (``native/``).  ``comanip.orchestrator.fmu_build`` reads them through ``importlib.resources``.
"""
