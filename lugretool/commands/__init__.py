"""What each ``lugretool`` command does, one function per command, called by the CLI layer."""
