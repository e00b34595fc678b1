"""The reproduction of Scheeres, Sawai et al., "Development of a Target Marker for Landing on Asteroids", with tmgym.

One module per figure or claim group (``fig02_optimal_release``, ``fig04_leading_trailing``, ``eq11_optimum_scan``,
``fig05_castalia``, ``fig06_settling``, ``fig09_12_bag_of_balls``, ``fig14_drop_test``, ``marker_design``), the
paper's parameters and shared helpers in ``common``, the verdict rules in ``verdicts``, and ``report``, which runs
them all and writes ``reports/paper/``. It uses tmgym only (no agents): run it with ``scripts/reproduce_paper.py``.
"""
