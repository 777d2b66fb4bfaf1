"""Per-format LogReader implementations (picked by `replay.factory.open_log`)."""
