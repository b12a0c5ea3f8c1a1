"""One module per `mca` command, each doing all of that command's work (see common.py)."""
