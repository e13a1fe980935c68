import warnings

import numba

# Numba's advice about contiguous matmul in the exact reference kernel is a
# performance note, not a fault.
warnings.filterwarnings("ignore", category=numba.NumbaPerformanceWarning)
