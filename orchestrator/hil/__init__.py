"""Hardware in the loop: the target side of the HIL link, and the system that puts the bridge in the loop.

* ``target``: ``comanip target``, the controller behind a UDP socket (the stand-in for a
  real-time board): the protocol's target side, ``TargetServer``, and its serving loop;
* ``dcp_target``: ``comanip target --dcp``, the controller as a DCP 1.0 slave
  (``docs/dcp-profile.md`` section 12);
* ``chaos``: the target's hidden fault injector (``--chaos SEED``);
* ``dcpx_schema``: the dcpx check against DCP 1.0's XSD (lxml);
* ``system``: ``ssp/comanip-hil.ssd``, the comanip system with the Controller component
  taken from the ComanipBridge FMU (``python -m comanip.orchestrator.hil.system``);
* ``bench``: ``python -m comanip.orchestrator.hil.bench``, round trip and lockstep speed on loopback, v1 and DCP.

The wire protocol and the host (bridge) side are ``hil_link`` (FMU side, standard library only).
"""
