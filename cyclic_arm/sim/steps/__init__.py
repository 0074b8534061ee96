"""Step loops: one interval of a closed loop at a time, in Python (the references) and compiled."""
