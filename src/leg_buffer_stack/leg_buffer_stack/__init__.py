"""leg_buffer_stack: the hot loop in one process (see stack.py)."""
