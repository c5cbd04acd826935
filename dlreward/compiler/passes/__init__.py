"""The passes, in pipeline order: `normalise` (atoms in normal form, equalities first), the
robustness reading `quantitative` (Q, Def. 2), `scaling` (Def. 4, 5), `rewards` (Def. 3,
Example 5), and `obligations` (Def. 4's proof obligations of each scaling function).

Each takes and returns immutable trees of the language; none imports a check or a back end."""
