"""Small test doubles shared by the tests (real physics, only the human replaced)."""


class ConstantForceHuman:
    """A 'human' that pushes with a constant force F [N] whatever the load does."""

    def __init__(self, fx, fy):
        self.fx, self.fy = fx, fy

    def step(self, t, x, y):
        return self.fx, self.fy, x, y


def cycle_rows(result, n_T):
    """Indices of full cycles' rows (drops the trailing final row)."""
    n = (len(result) - 1) // n_T * n_T
    return slice(0, n)
