"""A plan's numbers for the master and the metrics: ``master_options``, ``cycle_settings``, ``run_metrics``.

The run itself (the per-mode loop, the output folder, ``simulate``) is the library session's
(``orchestrator.session``); the sweep's workers use these to run and measure a point as it does.
"""

__all__ = ["master_options", "cycle_settings", "run_metrics"]


def cycle_settings(values):
    """(T, T0, Phi, F_max) of a run: the controller's cycle [s], its Phi, the human's saturation [N].

    ``values``: {'Component.name': value} applied (missing or non-numeric: the FMUs' defaults).
    """
    from comanip.controller.parameters import CONTROLLER_PARAMETERS as C
    from comanip.plant.parameters import HUMAN_PARAMETERS as H

    def value(key, default):
        v = values.get(key)
        return v if isinstance(v, (int, float)) and not isinstance(v, bool) else default

    return (value("Controller.T", C["T"][0]), value("Controller.T0", C["T0"][0]),
            value("Controller.Phi", C["Phi"][0]), value("Human.F_max", H["F_max"][0]))


def run_metrics(result, values, every_step=True):
    """metrics.json's numbers of one run (``cosim.metrics.mode_metrics``) with the cycle of ``values``."""
    from ..cosim.metrics import mode_metrics

    T, T0, _, F_max = cycle_settings(values)
    return mode_metrics(result, T, T0, F_max, every_step=every_step)


def master_options(plan, mode, **runtime):
    """The master's options for ``mode`` of ``plan``; ``runtime``: progress, real_time, late_budget, cpu, ...."""
    from ..cosim.master import MasterOptions

    return MasterOptions(step_size=plan.step, stop_time=plan.stop, start_time=plan.start, scheme=plan.scheme,
                         output_interval=plan.every, parameters=plan.parameters(mode), **runtime)
