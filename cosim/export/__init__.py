"""Export of the controller: the C step (``generate``), its ctypes test binding (``binding``), the
controller FMU and the system description of the plant and the controller."""
