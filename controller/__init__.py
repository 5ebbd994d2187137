"""The bottom layer: pure control code (the laws, the robots' models, the runtime contract
in ``contract.py``), measurements and references in, commands out, no I/O."""
