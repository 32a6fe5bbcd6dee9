"""The errors a user can meet, in a module that imports nothing heavy (the command line catches them)."""


def echo(text: object, limit: int = 100) -> str:
    """Text a message repeats (a user's input, a log's value, an exception's words): cut to a readable
    length (an input may be megabytes), saying how long it was."""
    text = str(text)
    return text if len(text) <= limit else f"{text[: max(limit - 20, 1)]}...({len(text)} characters)"


class ConfigError(ValueError):
    """Bad input: the message names the field, the rule and the value received."""


class ImpossibleInertia(ConfigError):
    """A body's principal inertias break the triangle inequality: no rigid body has them."""


class PhysicsError(RuntimeError):
    """The simulation diverged; the message names MuJoCo's warning and the simulated time."""

    def __init__(self, message: str, sim_time: float):
        super().__init__(message)
        self.sim_time = sim_time

    def __reduce__(self):  # so that it crosses from a worker process intact
        return (PhysicsError, (str(self), self.sim_time))


class Interrupted(Exception):
    """A stop was requested (SIGINT, SIGTERM) before the run began: nothing was written."""


class OutputWriteError(OSError):
    """An output could not be written while the command ran (a full or read-only disk)."""


class ArgumentTypeError(TypeError):
    """A Python API argument of the wrong type: the message names the argument, the type it must have
    and what it got (gyromj.arguments)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, outside a run's own handling (the command line raises it): an interruption like Ctrl-C, so
    that every ``except KeyboardInterrupt`` cleans up for it (pools cancelled, temporary files removed);
    exit 143."""
