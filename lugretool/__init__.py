"""lugretool: identify, replay and simulate pneumatic servo positioners with LuGre friction.

The public API is the names of ``__all__`` (docs/api.md lists them with the keywords they
share). They are imported when first used, so that ``import lugretool`` stays quick: the
compiled simulator, pandas and Dask load only with the functions that need them.
"""

from __future__ import annotations

from lugretool.errors import (
    DamagedLogError,
    IdentificationError,
    LogError,
    LugretoolError,
    ParameterError,
    SimulationError,
    UsageError,
)

__version__ = "0.1.0"

#: public name -> (module, name in the module)
_LAZY: dict[str, tuple[str, str]] = {
    # identification
    "identify_friction": ("lugretool.identify.friction", "identify_friction"),
    "identify_valve": ("lugretool.identify.valve", "identify_valve"),
    "identify_dynamic": ("lugretool.identify.dynamic", "identify_dynamic"),
    "identify_greybox": ("lugretool.identify.greybox", "identify_greybox"),
    "PlateauOptions": ("lugretool.identify.options", "PlateauOptions"),
    "IdimOptions": ("lugretool.identify.options", "IdimOptions"),
    "LevelsOptions": ("lugretool.identify.options", "LevelsOptions"),
    "UndeterminedError": ("lugretool.identify.outcome", "UndeterminedError"),
    "FrictionIdentification": ("lugretool.identify.outcome", "FrictionIdentification"),
    "ValveIdentification": ("lugretool.identify.valve", "ValveIdentification"),
    "DynamicIdentification": ("lugretool.identify.dynamic", "DynamicIdentification"),
    "GreyboxIdentification": ("lugretool.identify.greybox", "GreyboxIdentification"),
    # simulation
    "simulate": ("lugretool.sim.run", "simulate"),
    "run_protocol": ("lugretool.sim.protocol", "run_protocol"),
    "run_scenario": ("lugretool.sim.protocol", "run_scenario"),
    "SimulationResult": ("lugretool.sim.run", "SimulationResult"),
    "ProtocolOutcome": ("lugretool.sim.protocol", "ProtocolOutcome"),
    # replay and validation (``lugretool.replay`` and ``lugretool.validate`` are the packages)
    "replay_logs": ("lugretool.replay.run", "replay_logs"),
    "ReplayOutcome": ("lugretool.replay.run", "ReplayOutcome"),
    "ReplayResult": ("lugretool.replay.statistics", "ReplayResult"),
    "monitor_log": ("lugretool.monitor.run", "monitor_log"),
    "MonitorOutcome": ("lugretool.monitor.run", "MonitorOutcome"),
    "validate_log": ("lugretool.validate", "validate"),
    "validate_logs": ("lugretool.validate.runs", "validate_logs"),
    "ValidationResult": ("lugretool.validate", "ValidationResult"),
    "ValidationOutcome": ("lugretool.validate.runs", "ValidationOutcome"),
    # sweeps and the regression gate (``lugretool.check`` is the package)
    "load_spec": ("lugretool.sweep.spec", "load_spec"),
    "run_sweep": ("lugretool.sweep.run", "run_sweep"),
    "SweepOutcome": ("lugretool.sweep.run", "SweepOutcome"),
    "check_manifest": ("lugretool.check", "check"),
    "CheckOutcome": ("lugretool.check.manifest", "CheckOutcome"),
    # logs and parameters
    "read_log": ("lugretool.logs.read", "read_log"),
    "write_log": ("lugretool.logs.write", "write_log"),
    "BenchLog": ("lugretool.logs.benchlog", "BenchLog"),
    "load_setup": ("lugretool.params.files", "load_setup"),
    "save_setup": ("lugretool.params.files", "save_setup"),
    "preset": ("lugretool.params.files", "preset"),
    "Setup": ("lugretool.params.records", "Setup"),
    # how a long job reports, and where the compiled code is cached
    "Progress": ("lugretool.progress", "Progress"),
    "configure_cache": ("lugretool._cache", "configure_cache"),
}

__all__ = [
    "__version__",
    "LugretoolError",
    "UsageError",
    "ParameterError",
    "LogError",
    "DamagedLogError",
    "SimulationError",
    "IdentificationError",
    "identify_friction",
    "identify_valve",
    "identify_dynamic",
    "identify_greybox",
    "PlateauOptions",
    "IdimOptions",
    "LevelsOptions",
    "UndeterminedError",
    "FrictionIdentification",
    "ValveIdentification",
    "DynamicIdentification",
    "GreyboxIdentification",
    "simulate",
    "run_protocol",
    "run_scenario",
    "SimulationResult",
    "ProtocolOutcome",
    "replay_logs",
    "ReplayOutcome",
    "ReplayResult",
    "monitor_log",
    "MonitorOutcome",
    "validate_log",
    "validate_logs",
    "ValidationResult",
    "ValidationOutcome",
    "load_spec",
    "run_sweep",
    "SweepOutcome",
    "check_manifest",
    "CheckOutcome",
    "read_log",
    "write_log",
    "BenchLog",
    "load_setup",
    "save_setup",
    "preset",
    "Setup",
    "Progress",
    "configure_cache",
]


#: true for type checkers only: ``typing`` itself is not imported, so that ``import lugretool``
#: stays as quick as the import of its errors
TYPE_CHECKING = False


def __getattr__(name: str) -> object:
    """Import a public name of :data:`_LAZY` when it is first used (PEP 562)."""
    import importlib

    try:
        module, attribute = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'lugretool' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # what type checkers and editors see
    from lugretool._cache import configure_cache
    from lugretool.check import check as check_manifest
    from lugretool.check.manifest import CheckOutcome
    from lugretool.identify.dynamic import DynamicIdentification, identify_dynamic
    from lugretool.identify.friction import identify_friction
    from lugretool.identify.greybox import GreyboxIdentification, identify_greybox
    from lugretool.identify.options import IdimOptions, LevelsOptions, PlateauOptions
    from lugretool.identify.outcome import FrictionIdentification, UndeterminedError
    from lugretool.identify.valve import ValveIdentification, identify_valve
    from lugretool.logs.benchlog import BenchLog
    from lugretool.logs.read import read_log
    from lugretool.logs.write import write_log
    from lugretool.monitor.run import MonitorOutcome, monitor_log
    from lugretool.params.files import load_setup, preset, save_setup
    from lugretool.params.records import Setup
    from lugretool.progress import Progress
    from lugretool.replay.run import ReplayOutcome, replay_logs
    from lugretool.replay.statistics import ReplayResult
    from lugretool.sim.protocol import ProtocolOutcome, run_protocol, run_scenario
    from lugretool.sim.run import SimulationResult, simulate
    from lugretool.sweep.run import SweepOutcome, run_sweep
    from lugretool.sweep.spec import load_spec
    from lugretool.validate import ValidationResult
    from lugretool.validate import validate as validate_log
    from lugretool.validate.runs import ValidationOutcome, validate_logs
