"""
The command-line tools.

The sweep, the closed-loop adaptation run, the study, rendering and the atomic result
files they write.
"""
