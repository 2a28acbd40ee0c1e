"""Lowerings of the symbolic derivations: numpy/math, cvxpy, z3 and LaTeX.

Each lowering consumes the sympy expressions in :mod:`nsguard_ref.derivations`; none writes a
formula of its own. Tests check that the lowerings agree with sympy and with each other.
"""
