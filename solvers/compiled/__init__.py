"""The compiled path: the problem's cost, gradient and residuals generated as C (``codegen``), called
from numba loops through ``ccall``, the loops themselves (``*_kernel``) and the backends around them
(RCPROP, Gauss-Newton and RTI, the first-order baselines) on the shared ``loop``.
"""
