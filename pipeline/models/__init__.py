"""Analytic modules: the lumped-parameter builder and the paper's half-car modules."""
