"""Control-theoretic analysis of the group-based swarm (paper Sec. III-B, III-C).

* :mod:`stressbot_gym.analysis.lie`: exact Lie brackets of the embedded system's fields, Table IV,
  and :func:`~stressbot_gym.analysis.lie.accessibility_rank` (Theorem 1).
* :mod:`stressbot_gym.analysis.controllability`: the Sec. III-C control primitives and the
  Fig. 2d move, solved with the NC solver of :mod:`stressbot_gym.planning`.

Nothing here imports gymnasium.
"""

from stressbot_gym.analysis.lie import (
    BracketField,
    accessibility_rank,
    bracket,
    bracket_vectors,
    lie_bracket,
    table_iv,
    vector_field,
)

__all__ = [
    "BracketField",
    "accessibility_rank",
    "bracket",
    "bracket_vectors",
    "lie_bracket",
    "table_iv",
    "vector_field",
]
