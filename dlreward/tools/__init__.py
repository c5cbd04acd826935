"""Developer tools, above the library: they import the compiler, the front ends and the build,
and nothing of the library imports them (but the command line's `dlreward check`).

    check_generated  `dlreward check`: generated/ against a recompile of models/
    corpus           scripts/keymaerax-corpus.sh: every model of a KeYmaera X checkout
    differential     scripts/keymaerax-monitors.sh: dlreward's monitors against the ones
                     KeYmaera X's own tests print
"""
