"""hiergame_planner: hierarchical games under bounded rationality (Sarkar & Czarnecki, AAAI 2021).

Where each concept of the paper lives:

- ``game``               general N-agent K-level hierarchical game, backward induction
                         (Algorithm "Backward induction for a hierarchical game"); ``GameSpec``,
                         the input contract of the 2-level intersection game.
- ``utilities``          excitatory, vehicle- and pedestrian-inhibitory utilities (section
                         "Game Structure: Utilities"), pairwise distance tensors.
- ``solution_concepts``  maxmax / maxmin, pure Nash equilibria, Ql0, Ql1, QlkR, PNE-QE,
                         quantal responses and the model error eps_{i,b}.
- ``models``             the registry of the 30 behaviour models (synopsis table).
- ``trajectories``       trajectory samples along paths (S(1), S(1+B), S(1+G)).
- ``config``             every parameter, typed, with its documented default.
- ``reference``          brute-force enumeration used to check the vectorised solvers.

The core imports no ROS; the ``nodes`` package (ROS 2 adapters) is the only place that does.
"""

__version__ = "0.1.0"
