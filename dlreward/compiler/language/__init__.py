"""The `.mx` language: its syntax tree (`ast`), the walks over it (`traversal`), the built-in
functions (`functions`), exact and float evaluation of terms (`terms`), the parser (`parse`,
grammars/mx.lark), the name binding (`resolve`) and the readable printers (`show`).

Nothing here imports a pass, a check or a back end: every later layer reads the language."""
