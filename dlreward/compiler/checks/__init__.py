"""What checks a compiled model against an independent computation: the exact reference
(`exact`, rationals with float error bounds), the solver's states (`solver`, z3 through
`z3_printer`) and the generated sign test (`signtest`, templates `signtest*.py.j2`).

The back ends never import these; a check reads a back end's names (the generated module's
interface) to test it."""
