"""PMLSM X-Y plant simulation: the pure core (``pmlsm``, ``disturbance``, ``plant``)."""
