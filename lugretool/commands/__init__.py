"""The commands: what each ``lugretool`` command does, from its option values.

Each module turns the command's option values (strings, numbers, paths as typed on the command
line) into the arguments of one library call, checks them, naming the option when one is wrong,
and returns a typed summary. The CLI (:mod:`lugretool.cli`) only parses, calls one of these and
prints; the library below never names an option.
"""
