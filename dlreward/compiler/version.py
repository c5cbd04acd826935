"""dlreward's version, which every generated file records in its header.

A module of its own, importing nothing, so that whoever prints the version (a front end's
synthesised `.mx` file, the emitters, the cache key) needs no other part of the compiler."""

COMPILER_VERSION = "0.2.0"
