"""Least-squares terms of the optimizer, each with an analytic sparse Jacobian.

``orth`` (E_orth, Eq. 1, and the orientation hinge), ``shape`` (E_ratio, Eq. 2, congruence,
fairness), ``planar`` (E_plan, Eq. 3, and the unit-normal term), ``close`` (closeness to
positions or to a reference surface, sliding boundary), ``stars`` (vertex stars and 4-corner
white faces), ``base`` (the :class:`~checker_cad.solve.residuals.base.Term` interface).
"""
