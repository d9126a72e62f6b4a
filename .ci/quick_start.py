"""Print the README's quick-start commands, one per line: the ```sh blocks under "## Quick start".

    python .ci/quick_start.py README.md

Used by .ci/run, so that CI runs exactly what a new user reads.  Standard library only (it runs
before anything is installed).
"""

import re
import sys


def quick_start(text):
    """The commands of the ```sh blocks in the section headed "## Quick start" (one string per block)."""
    section = re.search(r"^## Quick start.*?$(.*?)(?=^## )", text, re.S | re.M)
    if section is None:
        raise SystemExit("README.md has no '## Quick start' section")
    blocks = re.findall(r"^```sh\n(.*?)^```", section.group(1), re.S | re.M)
    commands = [b.strip() for b in blocks]
    for c in commands:
        if "\n" in c:
            raise SystemExit(f"a quick-start block must be one command line, not {c!r}")
    return commands


if __name__ == "__main__":
    with open(sys.argv[1], encoding="utf-8") as fh:
        for command in quick_start(fh.read()):
            print(command)
