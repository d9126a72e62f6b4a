"""A sweep's request checked before any work: ``sweep_options`` (the table, the cluster, the files named) and
``require`` (the packages of the 'sweep' extra).  Each refusal is one line (``UserError``) naming an option as
the caller wrote it (``names``: {keyword: spelling}; ``comanip sweep`` passes ``CLI_NAMES``, its flags)."""

from pathlib import Path

from ..errors import UserError

__all__ = ["sweep_options", "require", "CLI_NAMES", "SWEEP_PACKAGES"]

CLI_NAMES = {key: "--" + key.replace("_", "-") for key in ("out", "workers", "scheduler", "recycle_after", "resume",
                                                          "overwrite", "csv", "ssv", "ssp")}
SWEEP_PACKAGES = {"distributed": "dask[distributed]", "pyarrow": "pyarrow", "tqdm": "tqdm"}


def require(*modules):
    """A UserError naming what to install if a package of the 'sweep' extra is missing."""
    import importlib.util

    missing = [SWEEP_PACKAGES[m] for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise UserError(f"comanip sweep needs {', '.join(missing)}: pip install 'comanip[sweep]' "
                        f"(or pip install {' '.join(repr(m) for m in missing)})")


def sweep_options(spec, out=None, csv=False, resume=False, overwrite=False, workers=None, scheduler=None,
                  in_process=False, native=False, loop=None, recycle_after=None, ssp=None, ssv=(), progress=None,
                  names=None):
    """The ``SweepOptions`` of a sweep of the spec file ``spec`` into the table ``out`` (default
    results/<spec name>.parquet), every option checked, the packages required."""
    from .runner import DEFAULT_RECYCLE_AFTER, SweepOptions, check_workers

    def n(key):
        return (names or {}).get(key, key)

    check_workers(workers, n("workers"))
    if workers is not None and scheduler:
        raise UserError(f"{n('workers')} is for the local cluster; with {n('scheduler')} the cluster's workers run "
                        "the sweep")
    if recycle_after is not None and recycle_after < 0:
        raise UserError(f"{n('recycle_after')} {recycle_after}: must be an integer >= 0 (0: never)")
    if resume and overwrite:
        raise UserError(f"{n('resume')} and {n('overwrite')}: give one")
    if scheduler and not scheduler.startswith(("tcp://", "tls://", "ws://", "wss://", "inproc://")):
        raise UserError(f"{n('scheduler')} {scheduler}: expected tcp://HOST:PORT")
    if not Path(spec).exists():
        raise UserError(f"{spec}: no such file")
    require("distributed", "pyarrow", "tqdm")
    table = Path(out) if out is not None else Path("results") / f"{Path(spec).stem}.parquet"
    if table.suffix != ".parquet":
        raise UserError(f"{n('out')} {table}: the table is a .parquet file ({n('csv')} adds a CSV beside it)")
    for path in ssv:
        if not Path(path).exists():
            raise UserError(f"{n('ssv')} {path}: no such file")
    if ssp is not None and not Path(ssp).exists():
        raise UserError(f"{n('ssp')} {ssp}: no such file")
    return SweepOptions(table=table, csv=csv, resume=resume, overwrite=overwrite, workers=workers, scheduler=scheduler,
                        in_process=in_process, native=native, loop=loop,
                        recycle_after=DEFAULT_RECYCLE_AFTER if recycle_after is None else recycle_after,
                        progress=progress, ssp=ssp, ssv=list(ssv))
