"""lugretool: identify, replay and simulate pneumatic servo positioners with LuGre friction."""

__version__ = "0.1.0.dev0"

from lugretool.errors import (
    LogError,
    LugretoolError,
    ParameterError,
    SimulationError,
)

__all__ = ["LugretoolError", "ParameterError", "LogError", "SimulationError", "__version__"]
