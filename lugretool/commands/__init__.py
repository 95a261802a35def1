"""Commands: what each CLI command does, from its option values, as a library call."""
