"""Study files that answer engineering questions (run them with ``cosim study``), and
the functions that draw their figures (``plot = "examples.studies.figures:..."``)."""
