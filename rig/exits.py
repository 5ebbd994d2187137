"""The rig's exit codes, defined once.

0 ok; 1 a run diverged or faulted, the controller refused a reading or a command, or
(``rig check``) a criterion failed; 2 bad usage or a bad scenario file; 128 + the signal
that stopped a run: 130 interrupted (SIGINT), 143 terminated (SIGTERM).
"""

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143
SIGNAL_EXIT = {"SIGINT": EXIT_INTERRUPTED, "SIGTERM": EXIT_TERMINATED}
