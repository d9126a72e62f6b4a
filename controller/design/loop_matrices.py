"""The sampled closed loop's matrices as a Python API: step matrices, one-cycle monodromy, radius, state spaces.

The full-cycle analysis of :mod:`.floquet` (``comanip design floquet``) as plain numpy arrays and, where
python-control is installed (``pip install comanip[control]``), ``control.StateSpace`` objects::

    from comanip.controller.design import loop_spec, cycle_matrices, cycle_state_space

    spec = loop_spec(20.0, h=2e-4, D=1, D_hat=0)          # 20 kg, a Jacobi host, no compensation
    c = cycle_matrices(spec)                               # c.monodromy (n, n), c.radius (7.97: unstable)
    sys = cycle_state_space(spec)                          # control.StateSpace, dt = T (one cycle)

What the matrices are
---------------------
The loop (plant + human + controller + the host's delay line, linearised at rest at a pose with a
constant load m) is T-periodic with N_T = T/h macro steps per cycle.  Its state x [SI units, see
``names``/``units``] at macro step k obeys, to first order about the equilibrium,

    x_{k+1} = A_k x_k + B_k u_k,   y_k = C x_k                      (k = 0 .. N_T - 1, A_{k+N_T} = A_k)

u = (x_d, y_d) [m], the offset of the human's target from the pose (H(s) of the human acts on
x_d - x); y = (x, y) [m], the load's position offset (the plant's outputs at t_k, so no feed-through).
The one-cycle monodromy Phi_T = A_{N_T-1} ... A_1 A_0 (eq. of the cycle map x_{c+1} = Phi_T x_c at
phase 0); the loop is stable iff its spectral radius is < 1 (the radius ``comanip design floquet`` prints).

States that no step ever reads nor writes (the predictor's memory with D^ = 0) are left out: they
would add eigenvalues 1 that no signal sees.  States overwritten before they are read within a
cycle (the held estimate, the delay line's phase output) stay in: their multipliers are 0.

All matrices come from central differences of the project's own one-step maps (``floquet.CycleLoop``,
the in-process closed loop's body), eps in scaled units (~1 N of force-equivalent effect), returned
in SI units (rad, rad/s, m, m/s, N, N m).
"""

from dataclasses import dataclass

import numpy as np

from .floquet import CycleLoop, LoopSpec, monodromy

__all__ = ["loop_spec", "LoopMatrices", "step_matrices", "cycle_matrices", "spectral_radius_of",
           "step_state_spaces", "cycle_state_space", "ControlMissing"]

INPUTS = (("x_d", "m"), ("y_d", "m"))  # the human's target offset from the pose
OUTPUTS = (("x", "m"), ("y", "m"))  # the load's position offset


class ControlMissing(ImportError):
    """python-control is not installed (``pip install comanip[control]`` or ``pip install control``)."""


def loop_spec(m, *, h=None, T=None, T0=None, Phi=None, gains=None, D=0, D_hat=None, s=1.0, M_min=None,
              K=None, Tz=None, Tp=None, pose="target", parameters=None):
    """The :class:`floquet.LoopSpec` of an operating point, by the paper's symbols.

    m: constant load [kg]; h: macro step = the controller's sampling step [s] (default 1e-4);
    T, T0: cycle and estimation window [s] (multiples of h; default 10 ms, 5 ms); Phi: wanted average
    amplification (Psi = (Phi T + T0)/(T - T0), eq. 31; default 3); gains: K_0..K_p [N/m, N s/m, ...]
    (default 1e5, -5); D: the host's delay [macro steps] (0 Gauss-Seidel, 1 Jacobi, D >= 2 Jacobi +
    D - 1); D_hat: the controller's compensation ``delay_steps`` (default: D); s: the nominal-model
    error (controller arm = s x the plant's); M_min: the predictor's mass [kg]; K [N/m], Tz, Tp [s]:
    the human's H(s) = K (Tz s + 1)/(Tp s + 1); pose: 'target', 'initial' or (theta1, theta2) [rad];
    parameters: further {'Component.name': value} (the project's parameter names, e.g. 'Human.F_max').
    """
    p = dict(parameters or {})
    named = {"Controller.T": T, "Controller.T0": T0, "Controller.Phi": Phi, "Controller.M_min": M_min,
             "Human.K": K, "Human.T_z": Tz, "Human.T_p": Tp}
    p.update({k: float(v) for k, v in named.items() if v is not None})
    if gains is not None:
        gains = [float(g) for g in gains]
        p["Controller.p"] = len(gains) - 1
        p.update({f"Controller.K_{i}": g for i, g in enumerate(gains)})
    if h is None:
        h = float(p.get("Controller.h", LoopSpec.h))
    p.setdefault("Controller.h", float(h))
    return LoopSpec(m=float(m), D=int(D), D_hat=int(D if D_hat is None else D_hat), s=float(s), pose=pose,
                    h=float(h), parameters=p)


@dataclass
class LoopMatrices:
    """The sampled loop of one operating point (SI units; n states kept, N_T macro steps per cycle).

    spec: the LoopSpec; h, T [s]; names, units: the n states; A: (N_T, n, n) step matrices A_k
    (None if only the cycle was asked for); B: (N_T, n, 2) [state unit / m]; C: (2, n) [m / state unit];
    monodromy: (n, n) Phi_T; B_cycle: (n, 2) the target held over a whole cycle, sum_k A_{N_T-1}..A_{k+1} B_k;
    radius: max |eig(Phi_T)| (< 1: stable); multipliers: eig(Phi_T), largest modulus first.
    """

    spec: LoopSpec
    h: float
    T: float
    names: list
    units: list
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    monodromy: np.ndarray
    B_cycle: np.ndarray
    radius: float
    multipliers: np.ndarray


def _as_spec(spec, kwargs):
    if isinstance(spec, LoopSpec):
        if kwargs:
            raise TypeError(f"a LoopSpec and keyword arguments {sorted(kwargs)}: give one of them")
        return spec
    return loop_spec(spec, **kwargs)


class _Linearised:
    """Central differences of one step / one cycle of ``CycleLoop`` in scaled coordinates (x = x* + S xi)."""

    def __init__(self, spec, eps):
        self.loop = CycleLoop(spec)
        self.x0 = self.loop.get_state()
        self.S = self.loop.scales()
        self.origin = self.loop.human.origin
        self.eps = eps
        self.n_T = self.loop.n_T

    def _run(self, x, k0, k1, target=(0.0, 0.0)):
        loop = self.loop
        loop.set_state(x)
        loop.human.origin = (self.origin[0] + target[0], self.origin[1] + target[1])
        try:
            for k in range(k0, k1):
                loop.step(k)
        finally:
            loop.human.origin = self.origin
        return loop.get_state()

    def state_jacobian(self, k0, k1):
        """(n, n) of the steps k0..k1-1, SI units."""
        n, S, e = len(self.x0), self.S, self.eps
        J = np.empty((n, n))
        for j in range(n):
            d = np.zeros(n)
            d[j] = e * S[j]
            J[:, j] = (self._run(self.x0 + d, k0, k1) - self._run(self.x0 - d, k0, k1)) / (2.0 * e)
        return J / S[None, :]

    def input_jacobian(self, k0, k1, du=1e-5):
        """(n, 2) of the target offset held over the steps k0..k1-1 [state unit / m]; du [m] ~ 0.5 N through K."""
        cols = []
        for t in ((du, 0.0), (0.0, du)):
            plus = self._run(self.x0, k0, k1, t)
            minus = self._run(self.x0, k0, k1, (-t[0], -t[1]))
            cols.append((plus - minus) / (2.0 * du))
        return np.array(cols).T

    def output_matrix(self):
        """(2, n): d(x, y of the load)/d(state) at a step's start [m / state unit] (depends on th1, th2 only)."""
        n, S, e = len(self.x0), self.S, self.eps
        C = np.zeros((2, n))
        for j in range(n):
            d = np.zeros(n)
            d[j] = e * S[j]
            ys = []
            for sign in (1.0, -1.0):
                self.loop.set_state(self.x0 + sign * d)
                ys.append(np.array(self.loop.plant_out()[4:6]))
            C[:, j] = (ys[0] - ys[1]) / (2.0 * d[j])
        self.loop.set_state(self.x0)
        return C


def _kept(A, tol=1e-9):
    """States some step reads or writes: all but those whose row and column are e_j in every A_k (to ``tol``)."""
    n = A.shape[-1]
    keep = np.ones(n, bool)
    for j in range(n):
        row, col = A[:, j, :].copy(), A[:, :, j].copy()
        row[:, j] -= 1.0
        col[:, j] -= 1.0
        keep[j] = np.abs(row).max() > tol or np.abs(col).max() > tol
    return keep


def _build(spec, eps, with_steps):
    lin = _Linearised(spec, eps)
    layout = lin.loop.layout()
    n_T, h = lin.n_T, lin.loop.h
    C = lin.output_matrix()
    if with_steps:  # every phase: A_k, B_k; the states some step uses
        A = np.array([lin.state_jacobian(k, k + 1) for k in range(n_T)])
        B = np.array([lin.input_jacobian(k, k + 1) for k in range(n_T)])
        keep = _kept(A)
        M, Bc = np.eye(len(lin.x0)), np.zeros((len(lin.x0), 2))
        for Ak, Bk in zip(A, B):
            M, Bc = Ak @ M, Ak @ Bc + Bk
        A, B = A[:, keep][:, :, keep], B[:, keep]
    else:  # the cycle: floquet's monodromy over its live states (the radius it prints)
        mono = monodromy(spec, eps)
        keep = mono.live
        M, Bc, A, B = mono.unscaled(), lin.input_jacobian(0, n_T), None, None
    M = M[np.ix_(keep, keep)]
    ev = np.linalg.eigvals(M)
    ev = ev[np.argsort(-np.abs(ev))]
    return LoopMatrices(spec=spec, h=h, T=n_T * h, names=[n for (n, *_), k in zip(layout, keep) if k],
                        units=[u for (_, u, *_), k in zip(layout, keep) if k], A=A, B=B, C=C[:, keep],
                        monodromy=M, B_cycle=Bc[keep], radius=float(np.abs(ev).max()), multipliers=ev)


def step_matrices(spec, eps=1e-3, **kwargs):
    """:class:`LoopMatrices` with the N_T step matrices A_k, B_k (and their product, the monodromy).

    ``spec``: a LoopSpec, or the load m [kg] with :func:`loop_spec`'s keywords (h, T, T0, Phi, gains, D,
    D_hat, s, M_min, K, Tz, Tp, pose, parameters).  Costs N_T one-step Jacobians (about one monodromy).
    """
    return _build(_as_spec(spec, kwargs), eps, with_steps=True)


def cycle_matrices(spec, eps=1e-3, **kwargs):
    """:class:`LoopMatrices` of the cycle only (A, B None): the monodromy, B_cycle, C, radius, multipliers."""
    return _build(_as_spec(spec, kwargs), eps, with_steps=False)


def spectral_radius_of(spec, eps=1e-3, **kwargs):
    """max |eig(Phi_T)|: < 1 the sampled closed loop is stable at ``spec`` (``comanip design floquet``'s radius)."""
    return monodromy(_as_spec(spec, kwargs), eps).spectral_radius


def _control():
    try:
        import control
    except ImportError:
        raise ControlMissing("python-control is not installed: pip install 'comanip[control]' (or control)") from None
    return control


def _labels(lm):
    return dict(inputs=[n for n, _ in INPUTS], outputs=[n for n, _ in OUTPUTS],
                states=[n.replace(".", "_").replace("[", "_").replace("]", "") for n in lm.names])


def step_state_spaces(spec, eps=1e-3, **kwargs):
    """[control.StateSpace(A_k, B_k, C, 0, dt=h) for k = 0 .. N_T - 1]: the sampled loop, one per phase.

    Inputs (x_d, y_d) [m], outputs (x, y) [m], states as :class:`LoopMatrices` names them (SI units).
    Applied in turn (phase k at macro step k mod N_T) they are the loop; their A's product is Phi_T.
    """
    control = _control()
    lm = step_matrices(spec, eps, **kwargs)
    zero = np.zeros((len(OUTPUTS), len(INPUTS)))
    return [control.ss(A, B, lm.C, zero, dt=lm.h, name=f"comanip_loop_phase_{k}", **_labels(lm))
            for k, (A, B) in enumerate(zip(lm.A, lm.B))]


def cycle_state_space(spec, eps=1e-3, **kwargs):
    """control.StateSpace(Phi_T, B_cycle, C, 0, dt=T): the loop sampled once a cycle (the lifted system).

    Its poles are the Floquet multipliers: the loop is stable iff every pole is inside the unit circle.
    Input: the human's target offset held over a cycle [m]; output: the load's offset at phase 0 [m].
    """
    control = _control()
    lm = cycle_matrices(spec, eps, **kwargs)
    zero = np.zeros((len(OUTPUTS), len(INPUTS)))
    return control.ss(lm.monodromy, lm.B_cycle, lm.C, zero, dt=lm.T, name="comanip_loop_cycle", **_labels(lm))
