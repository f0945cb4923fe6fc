"""Named scenarios (a registry of data), scenario files, and the command-line tools."""
