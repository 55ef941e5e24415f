"""What a select worker imports while it waits for its first task (`Engine.warm`): the task
functions, and the LAPACK and BLAS wrappers their solves call, which the task modules import
on first use only, so that select's driver (it imports them to plan, and solves nothing)
does not pay for scipy.linalg."""

import scipy.linalg.blas
import scipy.linalg.lapack  # noqa: F401

import sas_pipe.fitting.tasks  # noqa: F401
