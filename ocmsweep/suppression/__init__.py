"""Flutter suppression (Sections IV–V): the ASE servo loop, its OCM designs and runs."""
