"""The run as a library session: one home for what a run owns (docs/design.md, "The run session").

* ``outputs``: the output folder and its rule (a folder that shows the files of one run, never losing a user's);
* ``provenance``: where a run's results came from (version, commit, host, hashes);
* ``stops``: Ctrl-C and SIGTERM, acted on only where it is safe;
* ``plots``: the figures (the paper's Figs. 6-8, mass and amplification).
"""
