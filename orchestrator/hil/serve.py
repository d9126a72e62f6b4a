"""``comanip target``'s request as a library call: its options checked, the controller's values read, the
protocol's server run (``serve``).  Each refusal is one line (``UserError``) naming an option as the caller
wrote it (``names``: {keyword: spelling}; ``comanip target`` passes ``CLI_NAMES``, its flags)."""

from ..errors import UserError

__all__ = ["serve", "CLI_NAMES"]

CLI_NAMES = {key: "--" + key.replace("_", "-") for key in ("port", "spin_us", "write_dcpx", "dcp", "chaos",
                                                          "master_timeout", "ssv")}


def _check(port, spin_us, dcp, write_dcpx, chaos, master_timeout, n):
    from .dcp_target import MAX_MASTER_TIMEOUT_S

    if not 0 <= port <= 65535:
        raise UserError(f"{n('port')} {port}: must be an integer in [0, 65535] (0: a free port)")
    if spin_us is not None and not 0 <= spin_us <= 1e6:
        raise UserError(f"{n('spin_us')} {spin_us:g}: must be in [0, 1000000]")
    if not dcp and write_dcpx is not None:
        raise UserError(f"{n('write_dcpx')}: only with {n('dcp')} (a DCP slave has a slave description; v1 has none)")
    if dcp and chaos is not None:
        raise UserError(f"{n('chaos')}: only for the v1 target (not with {n('dcp')})")
    if master_timeout is not None:
        if not dcp:
            raise UserError(f"{n('master_timeout')}: only with {n('dcp')} (the v1 target's START takes a session over)")
        if not 0 < master_timeout <= MAX_MASTER_TIMEOUT_S:
            raise UserError(f"{n('master_timeout')} {master_timeout:g}: must be in (0, {MAX_MASTER_TIMEOUT_S:g}] s")


def _values(ssv, n):
    """The Controller.* values of the SSV file ``ssv`` (None: none) and the note the target prints of them."""
    if ssv is None:
        return {}, "paper scenario"
    from ..system.ssv import SSVError
    from ..system.xmlsafe import UnsafeXML
    from .target import values_from_ssv

    try:
        values, ignored = values_from_ssv(ssv)
    except (OSError, SSVError, UnsafeXML) as exc:
        raise UserError(f"{n('ssv')} {ssv}: {exc}") from None
    note = f"paper scenario + {len(values)} Controller.* values from {ssv}"
    return values, note + (f" ({ignored} other entries ignored)" if ignored else "")


def serve(host="127.0.0.1", port=None, ssv=None, dcp=False, write_dcpx=None, master_timeout=None, spin_us=None,
          chaos=None, names=None):
    """Serve the controller on udp ``host``:``port`` (None: the protocol's default; 0: a free port) until SIGINT or
    SIGTERM: the comanip v1 protocol, or with ``dcp`` a DCP 1.0 slave (``write_dcpx``: its slave description
    first; ``master_timeout`` [s]).  ``spin_us``: the poll after each datagram [us]; ``chaos``: v1's fault
    injector's seed.  Returns the exit status."""
    from comanip.hil_link.comanip_v1 import DEFAULT_PORT, SPIN_S

    def n(key):
        return (names or {}).get(key, key)

    port = DEFAULT_PORT if port is None else port
    _check(port, spin_us, dcp, write_dcpx, chaos, master_timeout, n)
    values, note = _values(ssv, n)
    if dcp:
        from .dcp_target import DEFAULT_MASTER_TIMEOUT_S, DcpxWriteError, run_dcp_target

        spin_s = 0.0005 if spin_us is None else spin_us * 1e-6
        timeout = DEFAULT_MASTER_TIMEOUT_S if master_timeout is None else master_timeout
        try:
            return run_dcp_target(host, port, values, note, write_dcpx=write_dcpx, spin_s=spin_s,
                                  master_timeout_s=timeout)
        except ValueError as exc:  # the controller's h is no DCP time resolution
            raise UserError(f"Controller.h: {exc}") from None
        except DcpxWriteError as exc:
            raise UserError(f"{n('write_dcpx')} {write_dcpx}: cannot write: {exc.strerror or exc}") from None
        except OSError as exc:
            raise UserError(f"cannot serve on udp {host}:{port}: {exc.strerror or exc}") from None
    from .target import run_target

    spin_s = SPIN_S if spin_us is None else spin_us * 1e-6
    try:
        return run_target(host, port, values, note, chaos_seed=chaos, spin_s=spin_s)
    except OSError as exc:
        raise UserError(f"cannot serve on udp {host}:{port}: {exc.strerror or exc}") from None
