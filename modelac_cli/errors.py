"""The error kinds every command maps to an exit code (DESIGN 4)."""


class InputError(Exception):
    """A usage or input error: bad option, wrong or damaged file. Exit code 2, one line."""

    exit_code = 2


class RobotFault(Exception):
    """The robot failed (link lost, watchdog, emergency stop). Exit code 3."""

    exit_code = 3
