"""The command-line tools: the sweep, the closed-loop adaptation run, the study, rendering
and the atomic result files they write."""
