"""sensorimotor: robot sensorimotor logs -> datasets -> internal models -> replays."""

from typing import Any

__all__ = ["__version__"]


def __getattr__(name: str) -> Any:
    # The version is looked up on first use: importing the package stays instant (the CLI's Ctrl-C handling
    # starts in `sensorimotor.cli`, so the less runs before it, the less a start-up Ctrl-C can hit unhandled).
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("sensorimotor")
        except PackageNotFoundError:  # running from a source tree that is not installed
            value = "0.0.0+unknown"
        globals()["__version__"] = value
        return value
    raise AttributeError(f"module 'sensorimotor' has no attribute {name!r}")
