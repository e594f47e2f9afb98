"""Readers and writers: every format in its own module, all producing or consuming core records."""
