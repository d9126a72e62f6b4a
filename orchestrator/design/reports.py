"""The text reports of ``comanip design``: each analysis' answer as the lines a terminal shows (strings; the
caller prints them).  Units as the analyses give them: kg, s, 1/s; times shown in ms where they are short."""

__all__ = ["analysis_text", "synthesis_text", "sampling_text", "cycle_text", "floquet_head", "floquet_text",
           "certify_text"]


def _g(x, unit="", digits=6):
    if x is None:
        return "n/a"
    return f"{x:.{digits}g}{(' ' + unit) if unit else ''}"


def _ms(x):
    return "n/a" if x is None else f"{x * 1e3:.4g} ms"


def _eigs(values):
    out = []
    for v in values:
        if isinstance(v, list):
            re, im = v[0] + 0.0, v[1] + 0.0  # no "-0"
            out.append(f"{re:.6g}{im:+.6g}j" if im else f"{re:.6g}")
        else:
            out.append(f"{v + 0.0:.6g}")
    return ", ".join(out)


def analysis_text(a):
    """``design analyze``'s answer (an ``AnalysisResult``): the certificate of Theorem 2 and its bounds."""
    g = ", ".join(f"K_{i} = {k:g}" for i, k in enumerate(a.gains))
    lines = [
        "Estimator certificate (Theorem 2, eqs. 15-19), one axis: the gains are the same on both axes",
        f"  gains           {g}   (p = {a.p})",
        f"  mass range      [{a.M_min:g}, {a.M_max:g}] kg, alpha = 1/(m + K_p) in [{a.alpha_lo:.6g}, {a.alpha_hi:.6g}]",
    ]
    for name, ev in a.vertex_eigenvalues.items():
        lines.append(f"  {name:15s} eigenvalues {_eigs(ev)} 1/s")
    lines.append(f"  certified       {'yes' if a.certified else 'NO'}")
    if a.reason:
        lines.append(f"  reason          {a.reason}")
    if a.rho_max > 0:
        lines.append(f"  rho_max         {a.rho_max:.6g} 1/s  (largest rho with a common P, eq. 15)")
    if a.P is not None:
        P = "[" + "; ".join(" ".join(f"{v:.6g}" for v in row) for row in a.P) + "]"
        lines += [
            f"  at rho          {a.rho:.6g} 1/s",
            f"  P               {P}  (SI units, scaled to lambda_min = 1)",
            f"  lambda min/max  {a.lambda_min:.6g} / {a.lambda_max:.6g}"
            + ("" if a.p == 1 else f"  (mixed units; in time unit 1/{a.omega:.4g} s: kappa = {a.kappa_scaled:.4g})"),
            f"  ISS gain        4/rho * lambda_max/lambda_min = {a.iss_gain:.6g} s  (eq. 19)",
            f"  beta            beta(r, t) = {a.beta_coefficient:.6g} r exp(-{a.beta_rate:.6g} t)  (eq. 18)",
            f"  settling (5 %)  bound 3*4/rho = {_ms(a.settling_time_bound_s)}"
            f" (with eq. 18's sqrt(kappa): {_ms(a.settling_time_bound_beta_s)});"
            f" exact worst {_ms(a.settling_time_exact_s)} at m = {a.settling_worst_mass_kg:g} kg"
            f" (M_min {_ms(a.settling_vertices_s.get('M_min'))}, M_max {_ms(a.settling_vertices_s.get('M_max'))})",
            f"  T0 range        {_ms(a.T0_min_s)} < T0 < T",
        ]
    return "\n".join(lines)


def sampling_text(s, rows=9):
    """``design sample``'s answer (a ``SamplingResult``): the spectral radius at ``rows`` masses and the limits."""
    lam = "pure load"
    if s.arm_inertia != [0.0]:
        lam = "arm inertia " + ", ".join(f"{v:.4g}" for v in s.arm_inertia) + " kg"
    g = ", ".join(f"K_{i} = {k:g}" for i, k in enumerate(s.gains))
    host = ""
    if s.delay_steps != [0] or s.compensation != [0]:
        host = ("; host delay [steps] " + ", ".join(f"{D}" for D in s.delay_steps) + ", controller delay_steps "
                + ", ".join(f"{c}" for c in sorted(set(s.compensation))))
        if any(s.compensation):
            host += f" (predictor mass M_min = {s.predictor_mass:g} kg)"
    lines = [
        f"Sampled-data estimator loop at h = {s.h:g} s ({g}; {lam}{host})",
        "  mass [kg]   spectral radius" + ("  (worst over the host delays)" if s.by_delay else ""),
    ]
    step = max(1, (len(s.spectral_radius) - 1) // (rows - 1))
    picked = s.spectral_radius[::step]
    if picked[-1] != s.spectral_radius[-1]:
        picked.append(s.spectral_radius[-1])
    for m, r in picked:
        lines.append(f"  {m:9.4g}   {r:.6f}{'' if r < 1 else '  UNSTABLE'}")
    lines.append(
        f"  stable over [{s.M_min:g}, {s.M_max:g}] kg: {'yes' if s.stable else 'NO'}"
        f" (worst radius {s.worst_radius:.6f} at m = {s.worst_mass:g} kg)"
    )
    if s.min_stable_mass is None:
        lines.append(f"  smallest stable mass at h: none (unstable at M_max = {s.M_max:g} kg)")
    elif s.min_stable_mass <= s.mass_search_floor:
        lines.append(f"  smallest stable mass at h: stable down to {s.mass_search_floor:g} kg (search floor)")
    else:
        lines.append(f"  smallest stable mass at h: {s.min_stable_mass:.6g} kg")
    lo, hi = s.step_search_range_s
    if s.max_stable_step_s is None:
        lines.append(f"  largest stable h at M_min: none (unstable even at h = {lo:g} s)")
    elif s.max_stable_step_s >= hi:
        lines.append(f"  largest stable h at M_min: >= {hi:g} s (search ceiling)")
    else:
        lines.append(f"  largest stable h at M_min: {s.max_stable_step_s:.6g} s")
    for d in s.by_delay or []:
        low = d["min_stable_mass"]
        low = "none" if low is None else f"{low:.4g} kg"
        lines.append(f"  host delay {d['delay_steps']} (delay_steps {d['compensation']}): "
                     f"{'stable' if d['stable'] else 'UNSTABLE'}, worst radius {d['worst_radius']:.6f} at "
                     f"m = {d['worst_mass']:g} kg, smallest stable mass {low}")
    return "\n".join(lines)


def cycle_text(c):
    """``design cycle``'s answer (a ``CycleResult``): T, T0, Psi (eq. 31) and the rules broken."""
    lines = [
        "Cycle (Section IV-B, eq. 31)",
        f"  T = {c.T:g} s (1/T = {c.cycle_frequency_hz:g} Hz), T0 = {c.T0:g} s, T - T0 = {c.amplification_time_s:g} s",
        f"  Phi = {c.Phi:g}  ->  Psi = (Phi T + T0)/(T - T0) = {c.Psi:.6g}",
    ]
    if c.settling_s is not None:
        lines.append(f"  estimator settling {c.settling_s:g} s")
    if c.warnings:
        lines += [f"  warning: {w}" for w in c.warnings]
    else:
        lines.append("  no rule broken")
    return "\n".join(lines)


def floquet_head(D, D_hat, s, h, q):
    """The first line of ``design floquet``'s answer: the loop analysed (host delay, compensation, model error,
    step h [s], pose q [rad])."""
    return (f"full-cycle stability: host delay D = {D}, compensation D^ = {D_hat}, model error "
            f"s = {s:g}, h = {h:g} s, pose ({q[0]:.4f}, {q[1]:.4f}) rad, constant load")


def floquet_text(head, mono=None, bound=None):
    """``design floquet``'s answer: ``head``, then the monodromy at one mass or the boundary over a range."""
    lines = [head]
    if mono is not None:
        r = mono.spectral_radius
        lead = ", ".join(f"{z:.4f}" for z in mono.eigenvalues[:6])
        lines.append(f"  spectral radius of the monodromy over one cycle: {r:.6f} "
                     f"({'stable' if r < 1 else 'UNSTABLE'}); {int(mono.live.sum())} live states of {len(mono.names)}, "
                     f"{mono.method} method, {mono.seconds:.2f} s")
        lines.append(f"  leading Floquet multipliers: {lead}")
    if bound is not None:
        if bound.verdict == "boundary" and bound.boundary is not None:
            lines.append(f"  lightest stable constant mass: {bound.boundary:.3f} kg (stable from there to "
                         f"{bound.m_hi:g} kg)")
        else:
            lines.append(f"  {bound.verdict} [{bound.m_lo:g}, {bound.m_hi:g}] kg")
        for m, kind in bound.crossings:
            lines.append(f"  the loop {kind} at {m:.3f} kg")
        lines.append(f"  {bound.n_monodromies} monodromies, {bound.seconds:.1f} s")
    return "\n".join(lines)


def certify_text(c):
    """``design certify``'s answer (a ``Certificate``), one line per number."""
    box = f"m in [{c.mass_range_kg[0]:g}, {c.mass_range_kg[1]:g}] kg"
    if c.human_gain_range:
        box += f", Human.K in [{c.human_gain_range[0]:g}, {c.human_gain_range[1]:g}] N/m"
    for name, r in (("T_z", c.human_tz_range), ("T_p", c.human_tp_range)):
        if r:
            box += f", Human.{name} in [{r[0]:g}, {r[1]:g}] s"
    times = "".join(f" x {len(g)} {name}" for name, g in (("T_z", c.grid_tz), ("T_p", c.grid_tp)) if g)
    lines = [f"time-varying load certificate: {box}, any change from one cycle (T = {c.T_s:g} s) to the next",
             f"  host delay D = {c.delay_steps}, compensation D^ = {c.compensation}, model error s = "
             f"{c.model_error:g}, linearised at the pose ({c.pose_rad[0]:.4f}, {c.pose_rad[1]:.4f}) rad",
             f"  LMI grid {len(c.grid_masses_kg)} masses x {len(c.grid_gains)} gains{times}, check grid "
             f"x{c.check_refine}; "
             f"largest constant-load spectral radius {c.spectral_radius_max:.6f}",
             f"  verdict: {c.verdict.upper() if not c.certified else 'CERTIFIED'}"]
    if c.rho_grid is not None:
        lines.append(f"  common P: max ||Phi_T||_P = {c.rho_grid:.6f} on the grid, {c.rho_check:.6f} on the check "
                     f"grid, Lipschitz bound {c.rho_bound:.6f} over the box (L_m = {_g(c.lipschitz_mass)} 1/kg"
                     + (f", L_K = {_g(c.lipschitz_gain)} m/N" if c.human_gain_range else "")
                     + "".join(f", L_{name} = {_g(v)} 1/s"
                               for name, v in (("Tz", c.lipschitz_tz), ("Tp", c.lipschitz_tp)) if v is not None)
                     + ")")
        lines.append(f"  V = x^T P x falls by at least {_g(c.rho_bound if c.certified else c.rho_check)}^2 per cycle; "
                     f"cond(P) = {c.kappa:.3g}")
    if c.reason:
        lines.append(f"  reason: {c.reason}")
    for name, r in (("upper end lowered", c.sub_range_keeping_lo), ("lower end raised", c.sub_range_keeping_hi)):
        if c.sub_range_tolerance_kg is not None:
            text = "none" if r is None else f"[{r[0]:.3f}, {r[1]:.3f}] kg"
            lines.append(f"  largest certified sub-range, {name}: {text} (to {c.sub_range_tolerance_kg:g} kg)")
    if c.dwell_time_searched_to is not None:
        text = (f"none up to {c.dwell_time_searched_to} cycles" if c.dwell_time_cycles is None else
                f"{c.dwell_time_cycles} cycles ({c.dwell_time_cycles * c.T_s * 1e3:g} ms) between changes")
        lines.append(f"  smallest certified dwell time: {text}")
    if c.worst_switching:
        w = c.worst_switching
        seq = " ".join(f"{p['mass_kg']:g}" + ("" if p["human_K"] is None else f"/{p['human_K']:g}")
                       + "".join(f"/{name}={p[key]:g}" for name, key in (("T_z", "human_T_z_s"), ("T_p", "human_T_p_s"))
                                 if p.get(key) is not None)
                       for p in w["sequence"])
        lines.append(f"  worst periodic switching found ({w['sequences_searched']} searched): [{seq}] repeated, "
                     f"growth {w['growth_per_cycle']:.6f} per cycle -- "
                     + ("it GROWS: no certificate exists" if w["grows"] else "none found that grows"))
    lines.append(f"  claims: {c.claims}")
    lines.append(f"  {c.monodromies} monodromies, {c.seconds:.1f} s")
    return "\n".join(lines)


def synthesis_text(s, sampled, note, step):
    """``design synthesize``'s answer: the gains (a ``SynthesisResult``), why rho was lowered (``note``), their
    certificate and the sampled loop at the step [s]."""
    lines = [f"Synthesised gains for rho = {s.rho:g} 1/s over [{s.M_min:g}, {s.M_max:g}] kg, K_{s.p} = {s.K_p:g}:",
             "  gains  " + ",".join(repr(k) for k in s.gains)]
    if note:
        lines.append(f"  note   {note}")
    lines += [analysis_text(s.analysis), sampling_text(sampled)]
    if not sampled.stable:
        lines.append(f"warning: the sampled loop is unstable at h = {step:g} s; lower rho or the step")
    return "\n".join(lines)
