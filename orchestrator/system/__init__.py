"""The system description: SSP 1.0 files read, written, packed and checked.

* ``ssd``: the System data model and the SSD reader/writer;
* ``ssv``: parameter sets (SSV files);
* ``parameters``: parameter values against the connector types (``check_types``: a Boolean or
  String for a Real is an error naming the parameter and the file);
* ``archive``: .ssp archives (pack, unpack, open safely, validate; an archive is self-contained);
* ``xmlsafe``: parsing XML from elsewhere (regular files only, no DTDs or entities, bounded size
  and depth);
* ``comanip``: comanip's own system (components, connections, parameter sets) as
  written to ``ssp/`` by ``python -m comanip.orchestrator.system``.

The data folder ``ssp/`` at the repository root holds what ``comanip`` writes.
"""
