"""The design commands as a library: ``comanip design`` parses its flags, calls one function of
``requests`` and prints its ``Answer`` (docs/design.md, "The run session": the same split as ``comanip run``).

* ``parameters``: the parameters a request analyses (``ssv`` files, then ``set``, then the options), the
  refusals of what an analysis cannot honour, each naming the argument as the caller wrote it;
* ``requests``: one function per subcommand (``analyze``, ``synthesize``, ``sample``, ``floquet``, ``certify``,
  ``cycle``), keyword arguments in, an ``Answer`` out (the JSON object, the text, the status, the files written);
* ``reports``: the text renderings, as strings.

``sample`` covers the estimation loop alone (pure load, the estimator and the host delay); ``floquet``
the complete sampled closed loop over one cycle T (arm linearised at a pose, constant load, human,
estimator, the estimate/apply switching, host delay D, compensation D^, a nominal-model error s): the
spectral radius of its monodromy matrix and, with a mass range, the lightest stable constant mass.
Its predictions agree with simulation (docs/stability.md); the estimation loop alone misses by 0.5-14 kg.

Every argument defaults to the paper's case (gains 1e5,-5; mass 10..50 kg; h = 1e-4 s; rho = 4000 1/s;
T = 10 ms, T0 = 5 ms, Phi = 3).  ``delay_steps`` is the host's extra delay in macro steps (0 Gauss-Seidel,
1 Jacobi-like hosts such as libcosim, ecos, Simulink); ``compensation`` the controller's delay_steps
parameter (default: the same as each host delay).  ``floquet``, ``certify`` and ``sample`` analyse the parameters
given (``ssv`` files, then ``set``, then the options) and refuse, with one line, a value they cannot honour or one
an option contradicts (``parameters``).  An answer's status: 0, or 1 a negative answer (analyze, certify: not
certified; sample: unstable somewhere in the mass range; floquet: unstable at the mass or over the whole range).
A user error is a ``UserError`` (exit status 2), the SDP solver's failure a ``SolverFailed`` (3).
"""
