"""The physics of the rig: pure functions of (state, input, parameters), SI units.

Numerical core: nothing here reads files, plots or knows of the CLI.
"""
