"""The problem every backend solves: the robot model, the problem's numbers, the CasADi OCP and the
hand-written costate gradient.

``spec`` and ``model`` load no CasADi (a scenario is read without it); ``ocp`` builds the symbolic
problem; ``adjoint`` is the paper's costate recursion in numpy.
"""
