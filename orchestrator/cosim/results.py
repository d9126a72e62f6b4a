"""A simulation result: column names and a 2-D array, one row per recorded communication point.

Columns: ``time`` [s] then ``Component.variable`` (in the variable's unit).  CSVs
are plain (one quoted header line, then numbers): readable by
``fmpy.util.read_csv``, ``csv`` and ``numpy.genfromtxt``, complete or not.  They are written to a
temporary name and renamed, so a file that looks complete is complete; whether a
run stopped early is said by its file name (``<mode>.partial.csv``) and by
metrics.json, never inside the CSV.
"""

from dataclasses import dataclass, field

import numpy as np

from ..files import write_atomic

__all__ = ["Result", "write_atomic"]


@dataclass
class Result:
    names: list
    data: np.ndarray
    info: dict = field(default_factory=dict)

    def __getitem__(self, name):
        try:
            return self.data[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"no column {name!r}; columns: {', '.join(self.names)}") from None

    @property
    def time(self):
        return self["time"]

    def __len__(self):
        return self.data.shape[0]

    def without_repeated_last_row(self):
        """This result without a last row at the same time as the one before it (a run that stopped in a step
        records the point it stopped at twice: once on the way, once as its end)."""
        if len(self) >= 2 and self.data[-1, 0] == self.data[-2, 0]:
            return Result(self.names, self.data[:-1], self.info)
        return self

    def csv_chunks(self, rows_per_chunk=4096):
        """The CSV as UTF-8 bytes, in pieces of ``rows_per_chunk`` rows (a long run's text never all in memory):
        a header line of quoted names, then one line of numbers (``repr``, exact) per row."""
        yield (",".join(f'"{n}"' for n in self.names) + "\n").encode()
        for i in range(0, len(self.data), rows_per_chunk):
            block = self.data[i:i + rows_per_chunk]
            yield "".join(",".join(repr(float(v)) for v in row) + "\n" for row in block).encode()

    def csv_text(self):
        """The whole CSV text (``csv_chunks`` joined)."""
        return b"".join(self.csv_chunks()).decode()

    def to_csv(self, path):
        """Write the CSV atomically; returns the path written."""
        write_atomic(path, self.csv_chunks())
        return path

    @classmethod
    def from_csv(cls, path):
        """Read a CSV written by ``to_csv`` ('#' lines, which older versions wrote into partial files, are skipped)."""
        with open(path) as f:
            lines = [line for line in f if not line.startswith("#")]
        names = [n.strip().strip('"') for n in lines[0].split(",")]
        data = np.loadtxt(lines[1:], delimiter=",", ndmin=2) if len(lines) > 1 else np.zeros((0, len(names)))
        return cls(names, data)
