"""The replay error family. Every error names the file and says what to do."""

from __future__ import annotations


class LogError(Exception):
    """Base of all log-reading errors (the CLI prints it on one line and exits 2)."""


class LogFormatError(LogError):
    """The file is not a log we can read (0 bytes, wrong format, unreadable header)."""


class LogCorruptError(LogError):
    """Damage inside a log (truncation, bad chunk). Raised only when nothing could be salvaged."""


class MissingTopicError(LogError):
    """A topic the task needs is not in the log. The message lists the topics the log has."""


class TopicChoiceError(LogError):
    """Topics were to be chosen by message type, and a role has several candidates."""


class FrameError(LogError):
    """The vessel frame cannot be told from the static tree, or a sensor frame has no transform."""


class ClockError(LogError):
    """The log's clocks make a request impossible (e.g. no lidar scan with a pose: two clocks)."""
