"""Per-format LogReader implementations (picked by `replay.reader.open_log`)."""
